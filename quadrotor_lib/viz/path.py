r"""Paths :math:`p_y` against :math:`p_x` of several trajectories in one equal-aspect plot."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .arrays import positions
from .style import (
    COLORS,
    LINESTYLES,
    OKABE_ITO,
    REFERENCE_STYLE,
    freeze_layout,
    new_axes,
    plane_axes,
    style_context,
)

__all__ = ["plot_path"]


def plot_path(
    paths: Mapping[str, np.ndarray],
    reference: np.ndarray | None = None,
    min_altitude: float | None = None,
    ax: Axes | None = None,
    title: str | None = None,
    *,
    mark_start: bool = True,
    figsize: tuple[float, float] = (4.3, 4.0),
    reference_label: str = "reference",
) -> Figure:
    """Overlay of the paths :math:`p_y` against :math:`p_x` of several trajectories.

    Parameters
    ----------
    paths : mapping of str to ndarray
        Labelled trajectories, time-major: states ``(T+1, 6)`` or positions ``(T+1, 2)``.
    reference : ndarray, shape (N+1, 6) or (N+1, 2), optional
        Reference states or positions, drawn dashed.
    min_altitude : float, optional
        Altitude bound: a horizontal line at ``min_altitude`` and the forbidden region
        :math:`p_y <` ``min_altitude`` shaded.
    ax : Axes, optional
        Axes to draw on; a new figure otherwise.
    title : str, optional
        Axes title.
    mark_start : bool
        Mark the first point of every path with a circle.
    reference_label : str
        Legend entry of ``reference`` (e.g. "plan" when the reference is a plan).
    figsize : tuple of float
        Size of a new figure in inches (default 12 cm wide).

    Returns
    -------
    Figure
        One equal-aspect axes labelled :math:`p_x` [m] and :math:`p_y` [m] with a legend.
    """
    with style_context():
        own = ax is None
        fig, ax = new_axes(ax, figsize)
        pts = []
        if reference is not None:
            R = positions(reference, "reference")
            ax.plot(R[:, 0], R[:, 1], **REFERENCE_STYLE, label=reference_label, zorder=2)
            pts.append(R)
        for k, (name, a) in enumerate(paths.items()):
            P = positions(a, f"paths[{name!r}]")
            color, ls = COLORS[k % len(COLORS)], LINESTYLES[k % len(LINESTYLES)]
            ax.plot(P[:, 0], P[:, 1], color=color, linestyle=ls, label=name, zorder=3)
            if mark_start and len(P):
                ax.plot(P[0, 0], P[0, 1], "o", color=color, markersize=4, zorder=4)
            pts.append(P)
        allp = np.concatenate(pts) if pts else np.zeros((1, 2))
        allp = allp[np.all(np.isfinite(allp), axis=1)]
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        if min_altitude is not None:
            lo[1], hi[1] = min(lo[1], min_altitude), max(hi[1], min_altitude)
        margin = 0.08 * max(float(np.max(hi - lo)), 1e-3)
        lo, hi = lo - margin, hi + margin
        if min_altitude is not None:
            lo[1] = min(lo[1], min_altitude - 2 * margin)
            ax.axhspan(lo[1] - 1e3 * (hi[1] - lo[1]), min_altitude, color=OKABE_ITO["vermillion"], alpha=0.12,
                       linewidth=0, zorder=1, label=f"$p_y < {min_altitude:g}$ m (forbidden)")
            ax.axhline(min_altitude, color=OKABE_ITO["vermillion"], linewidth=1.0, zorder=1)
        plane_axes(ax, lo, hi)
        ax.legend(loc="best")
        if title:
            ax.set_title(title)
        if own:
            freeze_layout(fig)
    return fig
