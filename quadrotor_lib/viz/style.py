r"""The figure style shared by every plot and animation of :mod:`quadrotor_lib.viz`.

One place for the text sizes (:data:`STYLE`, applied with :func:`style_context` while a
figure is built, or globally with :func:`apply_style`), the colour-blind-safe
Okabe--Ito palette (:data:`OKABE_ITO`), the line styles of references, bounds and pushes,
the axis labels with units (:func:`state_label`, :func:`control_label`) and the frozen
layout that makes repeated saves byte-identical (:func:`freeze_layout`).

Lines differ by dash pattern as well as by colour (:data:`LINESTYLES`), so the figures
stay readable in grey-scale print.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from cycler import cycler
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from ..course.model import CONTROL_NAMES, NU, PX, PY, STATE_NAMES, STATE_UNITS

__all__ = [
    "plane_axes",
    "OKABE_ITO",
    "COLORS",
    "LINESTYLES",
    "STYLE",
    "REFERENCE_STYLE",
    "SCENE_REFERENCE_STYLE",
    "BOUND_STYLE",
    "PUSH_STYLE",
    "BODY_COLOR",
    "THRUST_COLOR",
    "TIME_CMAP",
    "CONTROL_UNIT",
    "LOG_FLOOR",
    "style_context",
    "apply_style",
    "state_label",
    "control_label",
    "freeze_layout",
    "new_axes",
]

#: The Okabe--Ito colour-blind-safe palette.
OKABE_ITO: dict[str, str] = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "bluish_green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish_purple": "#CC79A7",
}

#: Line colours in the order they are used (yellow left out: too faint on white paper).
COLORS: tuple[str, ...] = tuple(
    OKABE_ITO[k] for k in ("blue", "vermillion", "bluish_green", "orange", "reddish_purple", "sky_blue", "black")
)

#: Dash patterns cycled together with :data:`COLORS` for several trajectories.
LINESTYLES: tuple[Any, ...] = ("-", (0, (5, 1.5)), (0, (1, 1)), "-.", (0, (3, 1, 1, 1, 1, 1)), "-", "--")

#: Line keywords of a reference trajectory (dashed grey).
REFERENCE_STYLE: dict[str, Any] = {"color": "0.35", "linestyle": "--", "linewidth": 1.2}
#: Line keywords of a reference path in a scene with the drawn body (a lighter grey).
SCENE_REFERENCE_STYLE: dict[str, Any] = {**REFERENCE_STYLE, "color": "0.45"}
#: Line keywords of a bound, e.g. the thrust limits (dotted vermillion: apart from the grey dashed reference).
BOUND_STYLE: dict[str, Any] = {"color": OKABE_ITO["vermillion"], "linestyle": ":", "linewidth": 1.2}
#: Line keywords of the vertical marks of external pushes.
PUSH_STYLE: dict[str, Any] = {"color": OKABE_ITO["reddish_purple"], "linestyle": "-", "linewidth": 0.9, "alpha": 0.9}
#: Colour of the drawn quadrotor body.
BODY_COLOR = "0.15"
#: Colour of the thrust arrows.
THRUST_COLOR = OKABE_ITO["vermillion"]
#: Colour map of time along a path: viridis without its pale yellow end (faint in print).
TIME_CMAP = ListedColormap(mpl.colormaps["viridis"](np.linspace(0.0, 0.85, 256)), name="viridis_print")
#: Values below this are clipped on logarithmic axes.
LOG_FLOOR = 1e-16

#: rc parameters of the print style (sizes in points; 9 pt text reads well at ~12 cm width).
STYLE: dict[str, Any] = {
    "font.size": 9.0,
    "axes.labelsize": 9.0,
    "axes.titlesize": 10.0,
    "figure.titlesize": 10.0,
    "xtick.labelsize": 9.0,
    "ytick.labelsize": 9.0,
    "legend.fontsize": 9.0,
    "legend.title_fontsize": 9.0,
    "legend.framealpha": 0.9,
    "legend.edgecolor": "0.8",
    "legend.handlelength": 2.4,
    "axes.grid": True,
    "grid.color": "0.85",
    "grid.linewidth": 0.6,
    "grid.linestyle": "-",
    "axes.axisbelow": True,
    "axes.linewidth": 0.8,
    "axes.prop_cycle": cycler(color=list(COLORS)),
    "lines.linewidth": 1.5,
    "lines.markersize": 4.0,
    "xtick.major.width": 0.8,
    "ytick.major.width": 0.8,
    "image.cmap": "viridis",
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
    "svg.fonttype": "none",
    "svg.hashsalt": "quadrotor_lib",
}

_SIZE_KEYS = (
    "font.size",
    "axes.labelsize",
    "xtick.labelsize",
    "ytick.labelsize",
    "legend.fontsize",
    "legend.title_fontsize",
)
#: Unit of the controls (rotor thrusts).
CONTROL_UNIT = "N"
_GREEK = frozenset({"theta", "omega", "phi", "psi", "alpha", "beta", "lambda", "mu", "tau"})


def _rc(font_size: float | None = None) -> dict[str, Any]:
    rc = dict(STYLE)
    if font_size is not None:
        for key in _SIZE_KEYS:
            rc[key] = float(font_size)
        rc["axes.titlesize"] = rc["figure.titlesize"] = float(font_size) + 1.0
    return rc


@contextlib.contextmanager
def style_context(font_size: float | None = None) -> Iterator[None]:
    """Context manager applying :data:`STYLE` (optionally with another base font size).

    Parameters
    ----------
    font_size : float, optional
        Size in points of labels, tick labels and legends (titles get one point more);
        default that of :data:`STYLE` (9 pt).

    Examples
    --------
    >>> with style_context():
    ...     fig, ax = plt.subplots()
    """
    with mpl.rc_context(_rc(font_size)):
        yield


def apply_style(font_size: float | None = None) -> None:
    """Apply :data:`STYLE` to the global :data:`matplotlib.rcParams` (e.g. once in a notebook).

    Parameters
    ----------
    font_size : float, optional
        Base font size in points, as in :func:`style_context`.
    """
    mpl.rcParams.update(_rc(font_size))


def _tex_name(name: str) -> str:
    return "\\" + name if name in _GREEK else name


def state_label(i: int, with_unit: bool = True) -> str:
    """Axis label of state ``i``, e.g. ``"$p_x$ [m]"`` or ``"$\\theta$ [rad]"``.

    Parameters
    ----------
    i : int
        State index in :math:`[p_x, v_x, p_y, v_y, \\theta, \\omega]`.
    with_unit : bool
        Append the unit in brackets.

    Returns
    -------
    str
    """
    label = f"${_tex_name(STATE_NAMES[i])}$"
    return f"{label} [{STATE_UNITS[i]}]" if with_unit else label


def control_label(j: int, with_unit: bool = True) -> str:
    """Axis label of control ``j``, e.g. ``"$u_1$ [N]"``.

    Parameters
    ----------
    j : int
        Control index in :math:`[u_1, u_2]`.
    with_unit : bool
        Append the unit (N) in brackets.

    Returns
    -------
    str
    """
    if not 0 <= j < NU:
        raise IndexError(f"control index must be in [0, {NU}), got {j}")
    label = f"${_tex_name(CONTROL_NAMES[j])}$"
    return f"{label} [{CONTROL_UNIT}]" if with_unit else label


def freeze_layout(fig: Figure) -> Figure:
    """Run the figure's layout engine once and keep the result (engine set to ``"none"``).

    Matplotlib's constrained layout does not settle on figures with equal-aspect axes or
    colour bars and moves the axes a little on every draw, so repeated saves would differ.
    Every figure created by this package is frozen before it is returned; call
    ``fig.set_layout_engine("constrained")`` before adding elements that need room.

    Parameters
    ----------
    fig : Figure

    Returns
    -------
    Figure
        ``fig`` itself.
    """
    engine = fig.get_layout_engine()
    if engine is not None and type(engine).__name__ != "PlaceHolderLayoutEngine":
        fig.draw_without_rendering()
        fig.set_layout_engine("none")
    return fig


def new_axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    """The figure of ``ax``, or a new figure of size ``figsize`` (constrained layout) and its axes.

    Parameters
    ----------
    ax : Axes or None
        Axes to draw on.
    figsize : tuple of float
        Size in inches of a new figure.

    Returns
    -------
    (Figure, Axes)
    """
    if ax is not None:
        return ax.get_figure(root=True), ax
    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    return fig, ax


def plane_axes(ax: Axes, lo: np.ndarray, hi: np.ndarray) -> Axes:
    """Set up ``ax`` as the vertical plane: limits ``lo`` to ``hi`` (m), equal aspect, the position labels."""
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(state_label(PX))
    ax.set_ylabel(state_label(PY))
    return ax

