"""The printed size of every glyph in the report's figures: text at least ``MIN_PT``, scripts ``MIN_SCRIPT_PT``.

The report's preamble logs every ``\\includegraphics`` with its printed width (``build/report.figsizes``,
one ``file width`` line each). A figure file is a PDF written by matplotlib: its text objects
(``BT ... ET``) select their font size with ``Tf`` in points of the figure's own MediaBox, and show
glyphs with ``Tj``/``TJ``; printed, a size is that ``Tf`` times the printed width over the MediaBox width.
Every size that shows a glyph is checked: the largest of a text object is its text (at least ``MIN_PT``),
a smaller one in the same object a script (a subscript, a log axis's exponent: at least ``MIN_SCRIPT_PT``).
Raster images (the animation frames) carry no text objects and are skipped.

``python tools/figure_fonts.py report/build/report.figsizes`` prints every figure's smallest
printed text and script and exits with an error when one is below its floor.
"""

from __future__ import annotations

import re
import sys
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MIN_PT = 7.0
MIN_SCRIPT_PT = 6.0
_OPS = re.compile(rb"/[^\s/]+\s+([\d.]+)\s+Tf|(?<![\w])(Tj|TJ)(?![\w])")
_GRAPHICS = (ROOT / "figures", ROOT / "benchmarks" / "results")


def glyph_sizes(content: bytes) -> list[tuple[float, float]]:
    """``(text size, script size)`` of every text object of a content stream that shows glyphs: the largest
    ``Tf`` that shows one, and the smallest (equal when the object has one size)."""
    out = []
    for block in re.findall(rb"\bBT\b(.*?)\bET\b", content, flags=re.S):
        size, shown = None, set()
        for match in _OPS.finditer(block):
            if match.group(1) is not None:
                size = float(match.group(1))
            elif size is not None:
                shown.add(size)
        if shown:
            out.append((max(shown), min(shown)))
    return out


def text_sizes(pdf: Path) -> tuple[float, list[tuple[float, float]]]:
    """``(MediaBox width, (text, script) sizes of every text object)`` of a matplotlib PDF, in its points."""
    data = pdf.read_bytes()
    box = re.search(rb"/MediaBox\s*\[\s*([-\d.]+)\s+([-\d.]+)\s+([-\d.]+)\s+([-\d.]+)\s*\]", data)
    if box is None:
        raise ValueError(f"{pdf}: no MediaBox")
    sizes = []
    for match in re.finditer(rb"stream\r?\n", data):
        end = data.find(b"endstream", match.end())
        try:
            content = zlib.decompress(data[match.end():end])
        except zlib.error:  # not a Flate stream (an image, a font program)
            continue
        sizes += glyph_sizes(content)
    return float(box.group(3)) - float(box.group(1)), sizes


def printed_sizes(figsizes: Path) -> dict[str, tuple[float, float]]:
    """The smallest printed text and script sizes (pt) of every PDF figure the report includes."""
    out: dict[str, tuple[float, float]] = {}
    for line in figsizes.read_text().splitlines():
        name, width = line.rsplit(" ", 1)
        name = name if Path(name).suffix else name + ".pdf"
        pdf = next((d / name for d in _GRAPHICS if (d / name).exists() and name.endswith(".pdf")), None)
        if pdf is None:
            continue
        natural, sizes = text_sizes(pdf)
        if sizes:
            scale = float(width.removesuffix("pt")) / natural
            text, script = min(t for t, _ in sizes), min(s for _, s in sizes)
            old = out.get(name, (float("inf"), float("inf")))
            out[name] = (min(old[0], scale * text), min(old[1], scale * script))
    return out


def check(figsizes: Path) -> list[str]:
    """The figures whose smallest printed text is below :data:`MIN_PT` or script below :data:`MIN_SCRIPT_PT`."""
    problems = []
    for name, (text, script) in sorted(printed_sizes(figsizes).items()):
        if text < MIN_PT - 0.05:
            problems.append(f"{name}: text of {text:.1f} pt at print size (at least {MIN_PT:g} pt)")
        if script < MIN_SCRIPT_PT - 0.05:
            problems.append(f"{name}: a script glyph of {script:.1f} pt at print size (at least {MIN_SCRIPT_PT:g} pt)")
    return problems


if __name__ == "__main__":
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "report" / "build" / "report.figsizes"
    for name, (text, script) in sorted(printed_sizes(path).items()):
        print(f"{text:5.1f} pt text, {script:5.1f} pt scripts  {name}")
    problems = check(path)
    if problems:
        sys.exit("\n".join(problems))
