"""Saving figures byte-reproducibly: the same figure always gives the same file."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib as mpl
from matplotlib.figure import Figure

from .style import STYLE, freeze_layout

__all__ = ["FIGURES_ENV", "REPRODUCIBLE_METADATA", "figures_dir", "save_figure"]

#: The environment variable that redirects what the notebooks write (``make test`` sets it to a temporary folder).
FIGURES_ENV = "QUADROTOR_FIGURES"

#: Metadata that removes the date and software stamps, per file format.
REPRODUCIBLE_METADATA: dict[str, dict[str, Any]] = {
    "pdf": {"CreationDate": None, "ModDate": None},
    "png": {"Software": None},
    "svg": {"Date": None},
    "ps": {"CreationDate": None},
    "eps": {"CreationDate": None},
}


def figures_dir(default: str | Path = "../figures") -> Path:
    """The folder the notebooks write their figures, animations, tables and macros to, created if missing.

    ``$QUADROTOR_FIGURES`` (:data:`FIGURES_ENV`) when it is set and not empty, else ``default``
    (the repository's ``figures/`` seen from ``notebooks/``). ``make test`` points it at a
    temporary folder, so that executing the notebooks under nbval rewrites no tracked file.
    """
    folder = Path(os.environ.get(FIGURES_ENV) or default)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def save_figure(
    fig: Figure,
    stem: str,
    directory: str | Path = "figures",
    formats: Sequence[str] = ("pdf", "png"),
    dpi: float = 150,
) -> list[Path]:
    """Save ``fig`` as ``directory/stem.<format>`` for each format, byte-reproducibly.

    Date and software stamps are removed from the metadata (:data:`REPRODUCIBLE_METADATA`:
    PDF ``CreationDate`` and ``ModDate``, PNG ``Software``, SVG ``Date``, PS
    ``CreationDate``), SVG ids are salted with a fixed string, and a figure still under a
    layout engine is laid out once and frozen first
    (:func:`~quadrotor_lib.viz.style.freeze_layout`), so saving the same figure twice, or
    the same plot built twice, gives identical bytes.

    Parameters
    ----------
    fig : Figure
        Figure to save.
    stem : str
        File name without extension.
    directory : str or Path
        Output directory, created if missing.
    formats : sequence of str
        File formats (extensions) to write.
    dpi : float
        Resolution of raster formats.

    Returns
    -------
    list of Path
        The written files, in the order of ``formats``.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    freeze_layout(fig)
    written = []
    rc = {k: STYLE[k] for k in ("pdf.fonttype", "ps.fonttype", "svg.fonttype", "svg.hashsalt")}
    with mpl.rc_context(rc):
        for fmt in formats:
            fmt = fmt.lower().lstrip(".")
            path = out / f"{stem}.{fmt}"
            fig.savefig(path, format=fmt, dpi=dpi, metadata=REPRODUCIBLE_METADATA.get(fmt), bbox_inches="tight",
                        pad_inches=0.03)
            written.append(path)
    return written
