r"""Tables and numbers for the report: plain-text and LaTeX number formats, Markdown, CSV and booktabs tables.

One source for the notebooks (e.g. the Part-1 ablation table) and the benchmark scripts: :func:`fmt`
(``digits`` significant digits, scientific for very small or large values), :func:`tex_num` (the same
in LaTeX), :func:`macro_value` (usable in text and math), :func:`tex_escape`, :func:`markdown_table`,
:func:`tex_tabular` (a booktabs ``tabular`` to ``\\input`` inside a table) and :func:`write_csv`.
"""

from __future__ import annotations

import csv
import math
import numbers
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

__all__ = ["fmt", "macro_value", "markdown_table", "tex_escape", "tex_num", "tex_tabular", "write_csv"]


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
