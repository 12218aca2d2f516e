"""Showing figures in Jupyter compactly: a palette PNG instead of the inline backend's full-colour one.

The line plots of this package use a few colours and their anti-aliased blends, so a
256-colour palette PNG looks the same as the inline backend's RGBA PNG in a smaller
file; notebooks that keep their outputs stay small enough to review. The encoding
is deterministic (median-cut quantization, no dithering, no metadata), so re-executing
a notebook does not change its outputs.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.figure import Figure
from PIL import Image

from .save import save_figure
from .style import freeze_layout

__all__ = ["figure_png", "save_and_show", "show_figure"]


def figure_png(fig: Figure, dpi: float = 100, colors: int = 256) -> bytes:
    """The figure as a palette PNG of at most ``colors`` colours.

    Parameters
    ----------
    fig : Figure
        Figure to encode (laid out and frozen first, see
        :func:`~quadrotor_lib.viz.style.freeze_layout`).
    dpi : float
        Resolution in dots per inch.
    colors : int
        Size of the palette, 2 to 256.

    Returns
    -------
    bytes
        The PNG file.

    Raises
    ------
    ValueError
        If ``colors`` is outside [2, 256].
    """
    if not 2 <= int(colors) <= 256:
        raise ValueError(f"colors must be in [2, 256], got {colors!r}")
    freeze_layout(fig)
    raw = io.BytesIO()
    fig.savefig(raw, format="png", dpi=dpi, bbox_inches="tight", pad_inches=0.03, metadata={"Software": None})
    raw.seek(0)
    with Image.open(raw) as image:
        palette = image.convert("RGB").quantize(colors=int(colors), method=Image.Quantize.MEDIANCUT,
                                                dither=Image.Dither.NONE)
    out = io.BytesIO()
    palette.save(out, format="png", optimize=True)
    return out.getvalue()


def show_figure(fig: Figure, dpi: float = 100, colors: int = 256) -> None:
    """Display ``fig`` in Jupyter as a palette PNG (:func:`figure_png`) and close it.

    Closing the figure keeps the inline backend from showing a second, full-colour copy.

    Parameters
    ----------
    fig : Figure
        Figure to show.
    dpi : float
        Resolution in dots per inch (100, like the inline backend).
    colors : int
        Size of the palette.
    """
    from IPython.display import Image as IPImage
    from IPython.display import display

    image = IPImage(data=figure_png(fig, dpi=dpi, colors=colors), format="png")
    plt.close(fig)
    display(image)


def save_and_show(fig: Figure, stem: str, directory: str | Path) -> None:
    """:func:`~.save.save_figure` ``fig`` as ``directory/stem.pdf`` and ``.png`` (for the report), then
    :func:`show_figure` it (for the notebook)."""
    save_figure(fig, stem, directory)
    show_figure(fig)
