r"""A static picture of a trajectory for print: body snapshots coloured by time along the path."""

from __future__ import annotations

import math
from typing import Any

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerPatch
from matplotlib.patches import FancyArrowPatch

from ..course.model import NU, NX, PX, PY, QuadrotorParams, check_params
from .arrays import check_time_major, positions
from .body import draw_quadrotor, scene_limits
from .style import SCENE_REFERENCE_STYLE, THRUST_COLOR, TIME_CMAP, freeze_layout, plane_axes, style_context

__all__ = ["filmstrip", "snapshot_indices"]


FILMSTRIP_WIDTH = 3.7  # in: the report prints the filmstrips at this width, so their text prints at its size


def _arclength(pos: np.ndarray) -> np.ndarray:
    seg = np.hypot(*np.diff(pos, axis=0).T) if len(pos) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(np.where(np.isfinite(seg), seg, 0.0))])


def _moving_window(pos: np.ndarray, fraction: float = 0.005) -> tuple[int, int]:
    """First and last index of the part of the path between ``fraction`` and ``1 - fraction`` of its length."""
    s = _arclength(pos)
    if s[-1] <= 0:
        return 0, len(pos) - 1
    start = max(int(np.searchsorted(s, fraction * s[-1], side="right")) - 1, 0)
    stop = min(int(np.searchsorted(s, (1.0 - fraction) * s[-1], side="left")), len(pos) - 1)
    return start, max(stop, start)


def snapshot_indices(pos: np.ndarray, first: int, last: int, n: int, spacing: str = "arclength") -> np.ndarray:
    """Indices of ``n`` snapshots between ``first`` and ``last`` (both included).

    Parameters
    ----------
    pos : ndarray, shape (T+1, 2)
        Positions of the path.
    first, last : int
        First and last index of the window.
    n : int
        Number of snapshots wanted (fewer when the window holds fewer states or two
        snapshots fall on the same state).
    spacing : {"arclength", "time"}
        Equally spaced along the path or in time.

    Returns
    -------
    ndarray of int
        Sorted, distinct indices.
    """
    if n == 1:
        return np.array([first])
    if last - first + 1 <= n:
        return np.arange(first, last + 1)
    s = _arclength(pos[first : last + 1])
    if spacing == "time" or s[-1] <= 0:
        return np.unique(np.round(np.linspace(first, last, n)).astype(int))
    idx = first + np.searchsorted(s, np.linspace(0.0, s[-1], n), side="left")
    idx[0], idx[-1] = first, last
    return np.unique(np.clip(idx, first, last))


def _window(pos: np.ndarray, window: tuple[float, float] | str | None, dt: float) -> tuple[int, int]:
    if window is None:
        return 0, len(pos) - 1
    if isinstance(window, str):
        if window != "auto":
            raise ValueError(f"window must be 'auto', None or (t_start, t_stop), got {window!r}")
        return _moving_window(pos)
    t0, t1 = (float(w) for w in window)
    first = int(np.clip(math.ceil(t0 / dt - 1e-9), 0, len(pos) - 1))
    return first, int(np.clip(math.floor(t1 / dt + 1e-9), first, len(pos) - 1))


def _arrow_handler_map() -> dict[type, Any]:
    def make_arrow(*, orig_handle, width, height, **_):  # matplotlib passes the legend box by keyword
        return FancyArrowPatch((0, 0.5 * height), (width, 0.5 * height), arrowstyle="-|>", mutation_scale=9,
                               color=orig_handle.get_edgecolor())

    return {FancyArrowPatch: HandlerPatch(patch_func=make_arrow)}


def filmstrip(
    x: np.ndarray,
    u: np.ndarray | None = None,
    *,
    params: QuadrotorParams | None = None,
    reference: np.ndarray | None = None,
    n_snapshots: int = 12,
    ax: Axes | None = None,
    title: str | None = None,
    dt: float | None = None,
    spacing: str = "arclength",
    window: tuple[float, float] | str | None = "auto",
    body_scale: float = 1.0,
    show_thrust: bool = True,
    figsize: tuple[float, float] | None = None,
    colorbar: bool = True,
    reference_label: str = "reference",
) -> Figure:
    """Static picture of a trajectory: body snapshots coloured by time along the path.

    Made for print: a new figure is 12 cm wide with 9 pt text. Its layout is computed
    once and frozen (see :func:`~quadrotor_lib.viz.style.freeze_layout`) so that saving
    it repeatedly gives identical files.

    Parameters
    ----------
    x : ndarray, shape (T+1, 6)
        States, time-major.
    u : ndarray, shape (T, 2), optional
        Rotor thrusts, drawn as arrows on the snapshots when ``show_thrust``.
    params : QuadrotorParams, optional
        Arm length, ``u_max`` and default ``dt``.
    reference : ndarray, shape (N+1, 6) or (N+1, 2), optional
        Reference states or positions, dashed.
    n_snapshots : int
        Number of bodies drawn (first and last state of the window included).
    ax : Axes, optional
        Axes to draw on; a new figure otherwise.
    title : str, optional
        Axes title.
    dt : float, optional
        Time step in s; default ``params.dt``.
    spacing : {"arclength", "time"}
        Snapshots equally spaced along the path (default) or in time.
    window : "auto", (t_start, t_stop) or None
        Time span of the snapshots and of the colour scale. ``"auto"`` (default) leaves
        out the still hover at the start and end (the first and last 0.5 % of the path
        length), so the colours resolve the manoeuvre itself; ``None`` uses the whole
        trajectory. The full path line is drawn in any case.
    body_scale : float
        Exaggeration of the drawn body (see :func:`~quadrotor_lib.viz.body.draw_quadrotor`).
    show_thrust : bool
        Draw thrust arrows when ``u`` is given.
    figsize : tuple of float, optional
        Size of a new figure in inches; default 4.72 in (12 cm) wide with a height
        fitted to the path.
    reference_label : str
        Legend entry of ``reference`` (e.g. "plan" when the reference is a plan).
    colorbar : bool
        Add a colour bar of the time in s.

    Returns
    -------
    Figure

    Raises
    ------
    ValueError
        On arrays that are not time-major, an empty ``x``, ``n_snapshots < 1``, or an
        unknown ``spacing`` or ``window``.
    """
    if spacing not in ("arclength", "time"):
        raise ValueError(f"spacing must be 'arclength' or 'time', got {spacing!r}")
    if int(n_snapshots) < 1:
        raise ValueError(f"n_snapshots must be >= 1, got {n_snapshots!r}")
    p = check_params(params)
    X = check_time_major(x, NX, "x")
    if len(X) < 1:
        raise ValueError("x must hold at least one state")
    U = None if u is None or not show_thrust else check_time_major(u, NU, "u")
    R = None if reference is None else positions(reference, "reference")
    step_dt = p.dt if dt is None else float(dt)
    pos = X[:, [PX, PY]]
    first, last = _window(pos, window, step_dt)
    idx = snapshot_indices(pos, first, last, int(n_snapshots), spacing)
    t_lo, t_hi = first * step_dt, last * step_dt
    norm = Normalize(t_lo, t_hi if t_hi > t_lo else t_lo + step_dt)
    thrust_length = 2.5 * p.arm

    reach = p.arm * body_scale * 1.3 + (thrust_length * 0.5 if U is not None else 0.0)
    lo, hi = scene_limits([pos] + ([R] if R is not None else []), reach)
    with style_context():
        own = ax is None
        if own:
            if figsize is None:
                aspect = float(np.clip((hi[1] - lo[1]) / (hi[0] - lo[0]), 0.4, 2.0))
                axes_width = FILMSTRIP_WIDTH - (1.35 if colorbar else 0.65)
                figsize = (FILMSTRIP_WIDTH, axes_width * aspect + (0.85 if title else 0.6))
            fig, ax = plt.subplots(figsize=figsize, layout="constrained")
        else:
            fig = ax.get_figure(root=True)
        if R is not None:
            ax.plot(R[:, 0], R[:, 1], **SCENE_REFERENCE_STYLE, label=reference_label, zorder=2)
        ax.plot(pos[:, 0], pos[:, 1], color="0.55", linewidth=1.0, label="path", zorder=2.5)
        for rank, k in enumerate(idx):
            control = None if U is None or len(U) == 0 else U[min(k, len(U) - 1)]
            draw_quadrotor(ax, X[k], control, p, color=TIME_CMAP(norm(k * step_dt)), body_scale=body_scale,
                           linewidth=2.5, thrust_length=thrust_length, zorder=4 + rank / len(idx))
        plane_axes(ax, lo, hi)
        handles, labels = ax.get_legend_handles_labels()
        if U is not None:
            handles.append(FancyArrowPatch((0, 0), (1, 0), arrowstyle="-|>", mutation_scale=9, color=THRUST_COLOR))
            labels.append(r"thrust $\propto u_i$")
        ax.legend(handles, labels, loc="best", handler_map=_arrow_handler_map())
        if colorbar:
            cb = fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=TIME_CMAP), ax=ax, shrink=0.9, pad=0.02, aspect=25)
            cb.set_label("$t$ [s]")
        if title:
            ax.set_title(title)
        if own:
            freeze_layout(fig)
    return fig
