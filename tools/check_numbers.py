"""Fail when the body of report.tex types a numeric result by hand instead of a generated macro.

``python tools/check_numbers.py [report/report.tex]`` prints every offending line and exits 1.

The rule: in the document body (``\\begin{document}`` .. ``\\end{document}``), after removing

* comments, ``verbatim`` environments and ``\\begin{equation}``-style *numbers* never appear
  (LaTeX numbers equations itself);
* the arguments of referencing and file commands (``\\label``, ``\\ref``, ``\\cref``, ``\\cite``,
  ``\\input``, ``\\includegraphics``, ``\\animategraphics``, ``\\graphicspath``, ``\\href``,
  ``\\url``), optional arguments ``[...]`` (placements, widths, ``\\animategraphics`` options) and
  the units of ``\\si{...}`` and of the second argument of ``\\qty{..}{..}``;
* lengths (a number followed by a TeX unit or ``\\linewidth``, ``\\textwidth``, ...),
* the argument of ``\\fixed{...}``, the report's explicit marker for a constant of the method typed
  in the text (e.g. the coefficients of a smooth step), which is not a result,

the text may contain *single-digit integers* only (``2\\pi``, ``k = 0``, ``x_{k+1}``, "Part 1"):
any number with two or more digits, a decimal point or an exponent must come from a macro
written by the notebooks or the benchmarks (``figures/*_macros.tex``,
``benchmarks/results/*_macros.tex``). ``\\num{\\Macro}`` and ``\\qty{\\Macro}{m}`` are fine;
``\\num{0.5}`` is not.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Commands whose (mandatory) arguments are names, keys or files, never results.
NAME_COMMANDS = (
    "label", "ref", "cref", "Cref", "eqref", "autoref", "pageref", "cite", "citep", "citet", "citealp",
    "input", "include", "includegraphics", "animategraphics", "graphicspath", "href", "url",
    "bibliography", "bibliographystyle", "si", "unit", "begin", "end", "FloatBarrier", "hypersetup",
    "setlength", "addtolength", "vspace", "hspace", "fixed",
)
LENGTH = r"(?:pt|mm|cm|in|em|ex|bp|sp|\\linewidth|\\textwidth|\\columnwidth|\\textheight|\\baselineskip)"
NUMBER = re.compile(r"(?<![A-Za-z@\\])(\d+(?:\.\d+)?|\.\d+)(?:[eE][-+]?\d+)?")


def _strip_comments(text: str) -> str:
    return re.sub(r"(?<!\\)%.*", "", text)


def _remove_arguments(text: str, command: str) -> str:
    """Drop ``\\command*[opt]{arg}{arg}...`` arguments (balanced braces), keeping the command name."""
    out, pos = [], 0
    pattern = re.compile(r"\\" + command + r"\*?(?![A-Za-z])")
    for match in pattern.finditer(text):
        if match.start() < pos:
            continue
        out.append(text[pos : match.end()])
        i = match.end()
        while i < len(text):
            while i < len(text) and text[i] in " \t":
                i += 1
            if i < len(text) and text[i] in "[{":
                close = "]" if text[i] == "[" else "}"
                depth, j = 0, i
                while j < len(text):
                    if text[j] == text[i]:
                        depth += 1
                    elif text[j] == close:
                        depth -= 1
                        if depth == 0:
                            break
                    j += 1
                i = j + 1
            else:
                break
        pos = i
    out.append(text[pos:])
    return "".join(out)


def _drop_qty_units(text: str) -> str:
    r"""``\qty{value}{unit}`` -> ``\qty{value}``: the unit is no result."""
    return re.sub(r"(\\qty\s*\{[^{}]*\})\s*\{[^{}]*\}", r"\1", text)


def body(text: str) -> str:
    """The document body of ``text`` (everything when there is no ``\\begin{document}``)."""
    start = text.find(r"\begin{document}")
    end = text.find(r"\end{document}")
    if start >= 0:
        text = text[start + len(r"\begin{document}") : end if end >= 0 else None]
    return text


def cleaned_lines(text: str) -> list[tuple[int, str, str]]:
    """(line number, original line, the line with every allowed context removed)."""
    offset = text[: text.find(r"\begin{document}")].count("\n") if r"\begin{document}" in text else 0
    lines = body(text).split("\n")
    result, in_verbatim = [], False
    for n, line in enumerate(lines):
        original = line
        if re.search(r"\\begin\{verbatim\*?\}", line):
            in_verbatim = True
        if in_verbatim:
            if re.search(r"\\end\{verbatim\*?\}", line):
                in_verbatim = False
            continue
        line = _strip_comments(line)
        line = _drop_qty_units(line)
        for command in NAME_COMMANDS:
            line = _remove_arguments(line, command)
        line = re.sub(r"\[[^\[\]]*\]", "", line)  # optional arguments: placements, widths, options
        line = re.sub(r"-?\d*\.?\d+\s*" + LENGTH, "", line)
        line = re.sub(r"\\[A-Za-z@]+", " ", line)  # command names
        result.append((offset + n + 1, original, line))
    return result


def literal_numbers(text: str) -> list[tuple[int, str, str]]:
    """(line number, number, line) of every number of two or more digits, a decimal or an exponent."""
    found = []
    for n, original, line in cleaned_lines(text):
        for match in NUMBER.finditer(line):
            token = match.group(0)
            if re.fullmatch(r"\d", token):
                continue
            found.append((n, token, original.strip()))
    return found


def main(argv: list[str]) -> int:
    path = Path(argv[1]) if len(argv) > 1 else ROOT / "report" / "report.tex"
    found = literal_numbers(path.read_text())
    for n, token, line in found:
        print(f"{path.name}:{n}: literal number {token!r} (use a generated macro): {line}")
    if found:
        print(f"{len(found)} literal numbers in {path}: every result must come from a *_macros.tex file")
        return 1
    print(f"{path.name}: no literal numeric result outside the generated macros")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
