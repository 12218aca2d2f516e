r"""Tables and numbers for the report: plain-text and LaTeX number formats, Markdown, CSV and booktabs tables.

One source for the notebooks (e.g. the Part-1 ablation table) and the benchmark scripts: :func:`fmt`
(``digits`` significant digits, scientific for very small or large values), :func:`tex_num` (the same
in LaTeX), :func:`macro_value` (usable in text and math), :func:`tex_escape`, :func:`markdown_table`,
:func:`tex_tabular` (a booktabs ``tabular`` to ``\\input`` inside a table) and :func:`write_csv`; and
:class:`Table`, the writer of one table in all three forms from its :class:`Column` specs.
"""

from __future__ import annotations

import csv
import math
import numbers
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["Column", "Table", "fmt", "macro_value", "markdown_table", "tex_escape", "tex_num", "tex_tabular",
           "write_csv"]


def fmt(x, digits: int = 3) -> str:
    """Plain text: ``digits`` significant digits, scientific for very small or large values."""
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, numbers.Integral):
        return str(int(x))
    x = float(x)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == 0:
        return "0"
    if abs(x) < 1e-3 or abs(x) >= 1e6:
        return f"{x:.{max(digits - 1, 0)}e}"
    decimals = max(digits - 1 - int(math.floor(math.log10(abs(x)))), 0)
    return f"{x:.{decimals}f}"


def tex_num(x, digits: int = 3) -> str:
    """LaTeX: like :func:`fmt`, scientific values as ``$a\\times10^{b}$``."""
    s = fmt(x, digits)
    m = re.fullmatch(r"(-?[0-9.]+)e([+-])0*([0-9]+)", s)
    if m:
        exp = ("-" if m.group(2) == "-" else "") + m.group(3)
        return f"${m.group(1)}\\times10^{{{exp}}}$"
    if s == "n/a":
        return "--"
    if s in ("inf", "-inf"):
        return "$\\infty$" if s == "inf" else "$-\\infty$"
    if s.startswith("-"):  # a minus sign, not a hyphen
        return f"${s}$"
    return s


def macro_value(x, digits: int = 3) -> str:
    """Macro body: a number usable in text and math (scientific values wrapped in ensuremath)."""
    s = tex_num(x, digits)
    if s.startswith("$") and s.endswith("$"):
        return "\\ensuremath{" + s[1:-1] + "}"
    return s


def tex_escape(s: str) -> str:
    repl = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
            "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}
    return "".join(repl.get(c, c) for c in str(s))


def write_csv(path: Path, rows: Sequence[Mapping], fieldnames: Sequence[str] | None = None) -> None:
    if fieldnames is None:
        fieldnames = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fieldnames, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in fieldnames})


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def tex_tabular(colspec: str, header: Sequence, groups: Sequence[Sequence[Sequence[str]]],
                comment: str = "", tabcolsep: str | None = None) -> str:
    """A booktabs ``tabular`` (to ``\\input`` inside a table); ``groups`` are separated by midrules.

    ``header`` is one row of cells, or a list of rows (e.g. names, then units).
    """
    lines = []
    if comment:
        lines += [f"% {line}" for line in comment.splitlines()]
    header_rows = [header] if isinstance(header[0], str) else header
    if tabcolsep:  # local to the enclosing table environment
        lines.append(f"\\setlength{{\\tabcolsep}}{{{tabcolsep}}}")
    lines += [f"\\begin{{tabular}}{{{colspec}}}", "\\toprule"]
    lines += [" & ".join(h) + " \\\\" for h in header_rows]
    lines.append("\\midrule")
    for g, rows in enumerate(groups):
        if g:
            lines.append("\\midrule")
        lines += [" & ".join(r) + " \\\\" for r in rows]
    lines += ["\\bottomrule", "\\end{tabular}", ""]
    return "\n".join(lines)


@dataclass(frozen=True)
class Column:
    """One column of a :class:`Table`: its Markdown header, its cell's value in a row, and how it prints.

    ``value`` is a row key (or index) or a function of the row; ``text`` prints the value in Markdown (:func:`fmt`
    by default; None: the column is not in the Markdown table), ``tex`` in LaTeX (:func:`tex_num`; None:
    not in the LaTeX table).
    """

    header: str
    value: str | int | Callable[[Mapping], Any]
    text: Callable[[Any], str] | None = fmt
    tex: Callable[[Any], str] | None = tex_num

    def get(self, row: Mapping) -> Any:
        return self.value(row) if callable(self.value) else row[self.value]


@dataclass(frozen=True)
class Table:
    """A table of result rows written as Markdown, a booktabs ``tabular`` and CSV from one list of columns.

    ``tex_header``: the LaTeX header rows (names, then units; default: the headers of the LaTeX columns,
    as LaTeX);
    ``tex_columns``: the LaTeX table's columns where their order differs (default: the columns with a
    ``tex`` format); ``colspec`` defaults to one left column, then right-aligned ones.
    """

    columns: Sequence[Column]
    tex_columns: Sequence[Column] | None = None
    tex_header: Sequence[Sequence[str]] | None = None
    colspec: str | None = None
    tabcolsep: str | None = None
    comment: str = ""

    def markdown(self, rows: Iterable[Mapping]) -> str:
        """The Markdown table of ``rows``, every column."""
        columns = [c for c in self.columns if c.text is not None]
        return markdown_table([c.header for c in columns], [[c.text(c.get(r)) for c in columns] for r in rows])

    @property
    def _tex_columns(self) -> list[Column]:
        return list(self.tex_columns) if self.tex_columns is not None else [c for c in self.columns if c.tex]

    def tex_cells(self, row: Mapping) -> list[str]:
        """The LaTeX cells of one row."""
        return [c.tex(c.get(row)) for c in self._tex_columns]

    def tabular(self, groups: Sequence[Sequence[Mapping | Sequence[str]]]) -> str:
        """The booktabs ``tabular`` of row ``groups`` (midrules between them); a row given as a list of
        strings (e.g. a group heading) is written as it is."""
        tex_columns = self._tex_columns
        header = self.tex_header or [[c.header for c in tex_columns]]
        body = [[r if _is_cells(r) else self.tex_cells(r) for r in g] for g in groups]
        return tex_tabular(self.colspec or "l" + "r" * (len(tex_columns) - 1), header, body,
                           comment=self.comment, tabcolsep=self.tabcolsep)

    def write(self, rows: Sequence[Mapping], *, md: Path | None = None, tex: Path | None = None,
              csv: Path | None = None, groups: Sequence[Sequence[Mapping | Sequence[str]]] | None = None,
              csv_fields: Sequence[str] | None = None) -> None:
        """Write the table of ``rows`` to the files given: ``md`` (the Markdown table alone), ``tex`` (the
        ``tabular`` of ``groups``, default one group of every row) and ``csv`` (the rows' raw values, the
        fields ``csv_fields`` or every key)."""
        if md is not None:
            Path(md).write_text(self.markdown(rows) + "\n")
        if tex is not None:
            Path(tex).write_text(self.tabular([rows] if groups is None else groups))
        if csv is not None:
            write_csv(Path(csv), rows, csv_fields)


def _is_cells(row) -> bool:
    return isinstance(row, (list, tuple)) and all(isinstance(c, str) for c in row)
