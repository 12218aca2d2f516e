"""The printed size of the text in the report's figures: every text element at least ``MIN_PT``.

The report's preamble logs every ``\\includegraphics`` with its printed width (``build/report.figsizes``,
one ``file width`` line each). A figure file is a PDF written by matplotlib: its text objects
(``BT ... ET``) select their font size with ``Tf`` in points of the figure's own MediaBox. A text
element's size is the largest ``Tf`` of its text object (a label with a subscript is one object:
its size is the label's, not the subscript's); printed, it is that size times the printed width
over the MediaBox width. Raster images (the animation frames) carry no text objects and are skipped.

``python tools/figure_fonts.py report/build/report.figsizes`` prints every figure's smallest
printed text and exits with an error when one is below ``MIN_PT``.
"""

from __future__ import annotations

import re
import sys
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MIN_PT = 7.0
_GRAPHICS = (ROOT / "figures", ROOT / "benchmarks" / "results")


def text_sizes(pdf: Path) -> tuple[float, list[float]]:
    """``(MediaBox width, the size of every text object)`` of a matplotlib PDF, in its points."""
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
        for block in re.findall(rb"\bBT\b(.*?)\bET\b", content, flags=re.S):
            found = [float(x) for x in re.findall(rb"/[^\s/]+\s+([\d.]+)\s+Tf", block)]
            if found:
                sizes.append(max(found))
    return float(box.group(3)) - float(box.group(1)), sizes


def printed_sizes(figsizes: Path) -> dict[str, float]:
    """The smallest printed text size (pt) of every PDF figure the report includes."""
    out: dict[str, float] = {}
    for line in figsizes.read_text().splitlines():
        name, width = line.rsplit(" ", 1)
        name = name if Path(name).suffix else name + ".pdf"
        pdf = next((d / name for d in _GRAPHICS if (d / name).exists() and name.endswith(".pdf")), None)
        if pdf is None:
            continue
        natural, sizes = text_sizes(pdf)
        if sizes:
            scale = float(width.removesuffix("pt")) / natural
            out[name] = min(out.get(name, float("inf")), scale * min(sizes))
    return out


def check(figsizes: Path) -> list[str]:
    """The figures whose smallest printed text is below :data:`MIN_PT`, as messages."""
    return [f"{name}: text of {size:.1f} pt at print size (at least {MIN_PT:g} pt)"
            for name, size in sorted(printed_sizes(figsizes).items()) if size < MIN_PT - 0.05]


if __name__ == "__main__":
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "report" / "build" / "report.figsizes"
    for name, size in sorted(printed_sizes(path).items()):
        print(f"{size:5.1f} pt  {name}")
    problems = check(path)
    if problems:
        sys.exit("\n".join(problems))
