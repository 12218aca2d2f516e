r"""Static, print-friendly figures of quadrotor trajectories, SQP convergence and solve times.

Every plotting function returns the :class:`~matplotlib.figure.Figure` it drew on and
takes its text sizes from one small style (:data:`STYLE`, applied with
:func:`style_context` while the figure is built, or globally with :func:`apply_style`).
Colours come from the colour-blind-safe Okabe--Ito palette (:data:`OKABE_ITO`), and lines
differ by dash pattern too, so the figures stay readable in grey-scale print.

Trajectories may be given time-first, shape ``(T+1, 6)``, or state-first, shape
``(6, T+1)`` as the course simulator returns them; controls likewise ``(T, 2)`` or
``(2, T)``. A square ``(6, 6)`` array is read time-first, as in
:func:`~quadrotor_lib.looping.loop_metrics`.

:func:`save_figure` writes PDF and PNG files whose bytes depend only on the figure
(no creation date or software stamp), so regenerating a report figure does not change it.
Figures created here are laid out once (constrained layout) and then frozen, see
:func:`freeze_layout`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
from cycler import cycler
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from . import model
from .model import CONTROL_NAMES, NU, NX, STATE_NAMES, STATE_UNITS, QuadrotorParams, check_params

__all__ = [
    "OKABE_ITO",
    "COLORS",
    "LINESTYLES",
    "STYLE",
    "style_context",
    "apply_style",
    "state_label",
    "control_label",
    "as_time_major",
    "plot_states_controls",
    "plot_convergence",
    "plot_path",
    "plot_solve_times",
    "save_figure",
    "freeze_layout",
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

_REFERENCE_COLOR = "0.35"
_REFERENCE_STYLE = {"color": _REFERENCE_COLOR, "linestyle": "--", "linewidth": 1.2}
_BOUND_STYLE = {"color": "0.3", "linestyle": ":", "linewidth": 1.2}
_PUSH_STYLE = {"color": OKABE_ITO["reddish_purple"], "linestyle": "-", "linewidth": 0.9, "alpha": 0.9}
_LOG_FLOOR = 1e-16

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


def _style(font_size: float | None = None) -> dict[str, Any]:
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
    with mpl.rc_context(_style(font_size)):
        yield


def apply_style(font_size: float | None = None) -> None:
    """Apply :data:`STYLE` to the global :data:`matplotlib.rcParams` (e.g. once in a notebook)."""
    mpl.rcParams.update(_style(font_size))


def _tex_name(name: str) -> str:
    greek = {"theta", "omega", "phi", "psi", "alpha", "beta", "lambda", "mu", "tau"}
    return "\\" + name if name in greek else name


def state_label(i: int, with_unit: bool = True) -> str:
    """Axis label of state ``i``, e.g. ``"$p_x$ [m]"`` or ``"$\\theta$ [rad]"``."""
    label = f"${_tex_name(STATE_NAMES[i])}$"
    return f"{label} [{STATE_UNITS[i]}]" if with_unit else label


def control_label(j: int, with_unit: bool = True) -> str:
    """Axis label of control ``j``, e.g. ``"$u_1$ [N]"``."""
    units = getattr(model, "CONTROL_UNITS", ("N",) * NU)
    label = f"${_tex_name(CONTROL_NAMES[j])}$"
    return f"{label} [{units[j]}]" if with_unit else label


def as_time_major(a: Any, width: int, name: str = "array") -> np.ndarray:
    """Return ``a`` as a float array of shape ``(T, width)``, transposing ``(width, T)`` input.

    A square array is taken as already time-major.

    Raises
    ------
    ValueError
        If ``a`` is not 2-D with one dimension equal to ``width``.
    """
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1 and width == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or width not in arr.shape:
        raise ValueError(f"{name} must have shape (T, {width}) or ({width}, T), got {arr.shape}")
    if arr.shape[1] != width:
        arr = arr.T
    return arr


def _positions(a: Any, name: str) -> np.ndarray:
    """``(T, 2)`` positions from states (either orientation) or from ``(T, 2)``/``(2, T)`` positions."""
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 2 and NX in arr.shape:
        return as_time_major(arr, NX, name)[:, [0, 2]]
    if arr.ndim == 2 and 2 in arr.shape:
        return as_time_major(arr, 2, name)
    raise ValueError(f"{name} must be states (T, 6)/(6, T) or positions (T, 2)/(2, T), got shape {arr.shape}")


def freeze_layout(fig: Figure) -> Figure:
    """Run the figure's layout engine once and keep the result (engine set to ``"none"``).

    Matplotlib's constrained layout does not settle on figures with equal-aspect axes or
    colour bars and moves the axes a little on every draw, so repeated saves would differ.
    Every figure created by this package is frozen before it is returned; call
    ``fig.set_layout_engine("constrained")`` before adding elements that need room.
    """
    engine = fig.get_layout_engine()
    if engine is not None and type(engine).__name__ != "PlaceHolderLayoutEngine":
        fig.draw_without_rendering()
        fig.set_layout_engine("none")
    return fig


def _new_axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.get_figure(root=True), ax
    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    return fig, ax


def _steps(t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knots and values for a ``steps-post`` line that also shows the last held interval."""
    n = min(len(values), len(t))
    if len(t) > n:
        return t[: n + 1], np.concatenate([values[:n], values[n - 1 : n]])
    return t[:n], values[:n]


# ----------------------------------------------------------------------------- states and controls


def plot_states_controls(
    t: np.ndarray | None,
    x: np.ndarray,
    u: np.ndarray | None,
    reference: np.ndarray | None = None,
    u_ref: np.ndarray | None = None,
    params: QuadrotorParams | None = None,
    push_times: Sequence[float] | None = None,
    title: str | None = None,
    *,
    label: str = "trajectory",
    figsize: tuple[float, float] = (10.0, 9.0),
    font_size: float | None = None,
) -> Figure:
    """Grid of the six states and the two rotor thrusts against time.

    Parameters
    ----------
    t : ndarray, shape (T+1,), or None
        Times of the states in s; ``None`` means ``k * params.dt``.
    x : ndarray, shape (T+1, 6) or (6, T+1)
        States :math:`[p_x, v_x, p_y, v_y, \\theta, \\omega]`.
    u : ndarray, shape (T, 2) or (2, T), or None
        Rotor thrusts, drawn as steps held over each interval ``[t_k, t_{k+1})`` (the
        last value is held to ``t[-1]``).
    reference : ndarray, shape (N+1, 6) or (6, N+1), optional
        Reference states, dashed, sampled on the same time grid and drawn over the times
        common with ``x``.
    u_ref : ndarray, shape (N, 2) or (2, N), optional
        Reference thrusts, dashed steps.
    params : QuadrotorParams, optional
        Source of the thrust bounds (dotted lines) and of ``dt`` when ``t`` is None.
    push_times : sequence of float, optional
        Instants in s of external pushes, drawn as thin vertical lines on every panel.
    title : str, optional
        Figure title.
    label : str
        Legend entry of the trajectory.
    figsize : tuple of float
        Figure size in inches.
    font_size : float, optional
        Base font size in points; by default scaled with the figure width so the text
        is 9 pt when the figure is printed 16 cm wide.

    Returns
    -------
    Figure
    """
    p = check_params(params)
    X = as_time_major(x, NX, "x")
    U = None if u is None else as_time_major(u, NU, "u")
    if t is None:
        t = np.arange(len(X)) * p.dt
    t = np.asarray(t, dtype=float).ravel()
    n = min(len(t), len(X))
    if n < 1:
        raise ValueError("x and t must hold at least one sample")
    if font_size is None:
        font_size = max(9.0, round(9.0 * figsize[0] / 6.3, 1))
    t_x = t[:n]

    with style_context(font_size):
        fig, axes = plt.subplots(4, 2, figsize=figsize, sharex=True, layout="constrained")
        handles: dict[str, Any] = {}
        for i in range(NX):
            ax = axes[i // 2, i % 2]
            (h,) = ax.plot(t_x, X[:n, i], color=COLORS[0], label=label)
            handles.setdefault(label, h)
            if reference is not None:
                R = as_time_major(reference, NX, "reference")
                m = min(len(R), len(t))
                (h,) = ax.plot(t[:m], R[:m, i], **_REFERENCE_STYLE, label="reference")
                handles.setdefault("reference", h)
            ax.set_ylabel(state_label(i))
        for j in range(NU):
            ax = axes[3, j]
            if U is not None and len(U) and len(t) > 0:
                tt, vv = _steps(t, U[:, j])
                (h,) = ax.plot(tt, vv, drawstyle="steps-post", color=COLORS[0], label=label)
                handles.setdefault(label, h)
            if u_ref is not None:
                UR = as_time_major(u_ref, NU, "u_ref")
                if len(UR):
                    tt, vv = _steps(t, UR[:, j])
                    (h,) = ax.plot(tt, vv, drawstyle="steps-post", **_REFERENCE_STYLE, label="reference")
                    handles.setdefault("reference", h)
            for bound in (p.u_min, p.u_max):
                h = ax.axhline(bound, **_BOUND_STYLE, label="thrust bounds")
            handles.setdefault("thrust bounds", h)
            span = p.u_max - p.u_min
            ax.set_ylim(p.u_min - 0.06 * span, p.u_max + 0.06 * span)
            ax.set_ylabel(control_label(j))
        for ax in axes.flat:
            for k, tp in enumerate(() if push_times is None else np.ravel(push_times)):
                h = ax.axvline(float(tp), **_PUSH_STYLE, label="push" if k == 0 else None)
                handles.setdefault("push", h)
            ax.yaxis.set_major_locator(MaxNLocator(nbins=5))
        for ax in axes[-1]:
            ax.set_xlabel("$t$ [s]")
        last = min(len(t), max(n, len(U) + 1 if U is not None else 0)) - 1
        if last > 0:
            axes[0, 0].set_xlim(t[0], t[last])
        fig.legend(
            list(handles.values()), list(handles.keys()), loc="outside lower center", ncols=len(handles),
            frameon=False,
        )
        if title:
            fig.suptitle(title)
        freeze_layout(fig)
    return fig


# ----------------------------------------------------------------------------- SQP convergence

_FINAL_MEASURED = ("converged", "max_iterations")


def plot_convergence(
    result: Any,
    title: str | None = None,
    *,
    figsize: tuple[float, float] = (6.3, 5.6),
) -> Figure:
    """Convergence of an SQP solve: KKT measures, cost and step length per iteration.

    Parameters
    ----------
    result : SQPResult
        Needs ``history`` (a list of :class:`~quadrotor_lib.sqp.SQPIteration` with
        ``iteration``, ``cost``, ``primal_infeasibility``, ``stationarity``,
        ``kkt_residual`` and ``step_length``) and the final ``cost``,
        ``primal_infeasibility`` and ``stationarity``. The final values are appended
        as one more iteration when they were measured at a new iterate (status
        ``"converged"`` or ``"max_iterations"``); after a failed line search or QP the
        final iterate is the last one in the history, so nothing is appended. The final
        KKT residual is ``result.kkt_residual`` if present, else the maximum of primal
        infeasibility and stationarity.
    title : str, optional
        Figure title; default names the status and the number of iterations.
    figsize : tuple of float
        Figure size in inches.

    Returns
    -------
    Figure
        Three panels sharing the iteration axis: semilogy of primal infeasibility,
        stationarity and KKT residual (values clipped to 1e-16), the cost, and the
        accepted step length.
    """
    history = list(getattr(result, "history", []) or [])
    it = np.array([h.iteration for h in history], dtype=float)
    cost = np.array([h.cost for h in history], dtype=float)
    primal = np.array([h.primal_infeasibility for h in history], dtype=float)
    stat = np.array([h.stationarity for h in history], dtype=float)
    kkt = np.array([h.kkt_residual for h in history], dtype=float)
    step = np.array([h.step_length for h in history], dtype=float)
    status = getattr(result, "status", None)
    if not history or status is None or status in _FINAL_MEASURED:
        f_primal = float(result.primal_infeasibility)
        f_stat = float(result.stationarity)
        f_kkt = float(getattr(result, "kkt_residual", max(f_primal, f_stat)))
        it = np.append(it, it[-1] + 1 if len(it) else 0)
        cost = np.append(cost, float(result.cost))
        primal, stat, kkt = np.append(primal, f_primal), np.append(stat, f_stat), np.append(kkt, f_kkt)

    with style_context():
        fig, (ax_kkt, ax_cost, ax_step) = plt.subplots(
            3, 1, figsize=figsize, sharex=True, layout="constrained", height_ratios=(3.0, 2.0, 1.2)
        )
        series = (
            ("primal infeasibility", primal, "o"),
            ("stationarity", stat, "s"),
            ("KKT residual", kkt, "^"),
        )
        for k, (name, values, marker) in enumerate(series):
            ax_kkt.semilogy(
                it, np.clip(values, _LOG_FLOOR, None), color=COLORS[k], linestyle=LINESTYLES[k], marker=marker,
                markersize=3.5, label=name,
            )
        ax_kkt.set_ylabel("residual (inf-norm)")
        ax_kkt.legend(loc="best")
        positive = cost[np.isfinite(cost)]
        log_cost = positive.size > 0 and positive.min() > 0 and positive.max() / positive.min() > 100
        ax_cost.plot(it, cost, color=COLORS[0], marker="o", markersize=3.5)
        if log_cost:
            ax_cost.set_yscale("log")
        ax_cost.set_ylabel("cost")
        ax_step.plot(it[: len(step)], step, linestyle="none", marker="D", markersize=4, color=COLORS[1])
        ax_step.set_ylim(-0.05, 1.1)
        ax_step.set_yticks([0.0, 0.5, 1.0])
        ax_step.set_ylabel("step\nlength")
        ax_step.set_xlabel("SQP iteration")
        ax_step.xaxis.set_major_locator(MaxNLocator(integer=True))
        if title is None and status is not None:
            title = f"SQP: {status.replace('_', ' ')}, {getattr(result, 'iterations', len(history))} iterations"
        if title:
            fig.suptitle(title)
        freeze_layout(fig)
    return fig


# ----------------------------------------------------------------------------- paths


def plot_path(
    paths: Mapping[str, np.ndarray],
    reference: np.ndarray | None = None,
    min_altitude: float | None = None,
    ax: Axes | None = None,
    title: str | None = None,
    *,
    mark_start: bool = True,
    figsize: tuple[float, float] = (4.7, 4.4),
) -> Figure:
    """Overlay of the paths :math:`p_y` against :math:`p_x` of several trajectories.

    Parameters
    ----------
    paths : mapping of str to ndarray
        Labelled trajectories: states ``(T+1, 6)``/``(6, T+1)`` or positions
        ``(T+1, 2)``/``(2, T+1)``.
    reference : ndarray, optional
        Reference states or positions, drawn dashed.
    min_altitude : float, optional
        Altitude bound: a horizontal line at ``min_altitude`` and the forbidden region
        :math:`p_y <` ``min_altitude`` shaded.
    ax : Axes, optional
        Axes to draw on; a new figure otherwise.
    title : str, optional
    mark_start : bool
        Mark the first point of every path with a circle.
    figsize : tuple of float
        Size of a new figure in inches (default 12 cm wide).

    Returns
    -------
    Figure
    """
    with style_context():
        own = ax is None
        fig, ax = _new_axes(ax, figsize)
        pts = []
        if reference is not None:
            R = _positions(reference, "reference")
            ax.plot(R[:, 0], R[:, 1], **_REFERENCE_STYLE, label="reference", zorder=2)
            pts.append(R)
        for k, (name, a) in enumerate(paths.items()):
            P = _positions(a, f"paths[{name!r}]")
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
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(state_label(0))
        ax.set_ylabel(state_label(2))
        ax.legend(loc="best")
        if title:
            ax.set_title(title)
        if own:
            freeze_layout(fig)
    return fig


# ----------------------------------------------------------------------------- solve times


def plot_solve_times(
    times_s: Mapping[str, np.ndarray],
    period: float | None = None,
    ax: Axes | None = None,
    *,
    params: QuadrotorParams | None = None,
    kind: str = "series",
    title: str | None = None,
    figsize: tuple[float, float] = (6.3, 3.4),
) -> Figure:
    """Per-step solve times of one or more controllers against the control period.

    Parameters
    ----------
    times_s : mapping of str to ndarray
        Labelled solve times in seconds, one per control step.
    period : float, optional
        Control period in s (default ``params.dt``, 40 ms), a horizontal line labelled
        ``"control period 40 ms"``.
    ax : Axes, optional
        Axes to draw on; a new figure otherwise.
    params : QuadrotorParams, optional
        Source of the default period.
    kind : {"series", "hist"}
        ``"series"``: time in ms (log scale) against step index; ``"hist"``: histogram of
        the times on logarithmic bins, the period a vertical line.
    title : str, optional
    figsize : tuple of float
        Size of a new figure in inches.

    Returns
    -------
    Figure
        Legend entries carry the median and maximum of each series.
    """
    if kind not in ("series", "hist"):
        raise ValueError(f"kind must be 'series' or 'hist', got {kind!r}")
    if period is None:
        period = check_params(params).dt
    period_ms = 1e3 * float(period)
    data = {name: 1e3 * np.asarray(v, dtype=float).ravel() for name, v in times_s.items()}
    with style_context():
        own = ax is None
        fig, ax = _new_axes(ax, figsize)
        finite = [v[np.isfinite(v) & (v > 0)] for v in data.values()]
        finite = [v for v in finite if v.size]
        vmin = min([v.min() for v in finite] + [period_ms])
        vmax = max([v.max() for v in finite] + [period_ms])
        for k, (name, v) in enumerate(data.items()):
            ok = v[np.isfinite(v)]
            stats = f" (median {np.median(ok):.3g} ms, max {ok.max():.3g} ms)" if ok.size else ""
            color = COLORS[k % len(COLORS)]
            if kind == "series":
                ax.plot(np.arange(len(v)), np.clip(v, _LOG_FLOOR, None), color=color,
                        linestyle=LINESTYLES[k % len(LINESTYLES)], linewidth=1.0, label=name + stats)
            else:
                bins = np.geomspace(vmin / 1.2, vmax * 1.2, 40)
                ax.hist(np.clip(ok, _LOG_FLOOR, None), bins=bins, histtype="step", color=color, linewidth=1.3,
                        label=name + stats)
        line_kw = {"color": "0.2", "linestyle": "--", "linewidth": 1.2, "label": f"control period {period_ms:g} ms"}
        if kind == "series":
            ax.axhline(period_ms, **line_kw)
            ax.set_yscale("log")
            ax.set_xlabel("control step")
            ax.set_ylabel("solve time [ms]")
            # head room above the data for the legend (about one text line per entry)
            bottom = vmin / 1.5
            frac = min(0.6, 0.04 + 0.085 * (len(data) + 1) * 3.4 / fig.get_figheight())
            span = np.log10(vmax * 1.2 / bottom)
            ax.set_ylim(bottom, vmax * 1.2 * 10 ** (frac * span / (1.0 - frac)))
        else:
            ax.axvline(period_ms, **line_kw)
            ax.set_xscale("log")
            ax.set_xlabel("solve time [ms]")
            ax.set_ylabel("control steps")
        ax.legend(loc="upper left" if kind == "series" else "best")
        if title:
            ax.set_title(title)
        if own:
            freeze_layout(fig)
    return fig


# ----------------------------------------------------------------------------- saving

_REPRODUCIBLE_METADATA: dict[str, dict[str, Any]] = {
    "pdf": {"CreationDate": None, "ModDate": None},
    "png": {"Software": None},
    "svg": {"Date": None},
    "ps": {"CreationDate": None},
    "eps": {"CreationDate": None},
}


def save_figure(
    fig: Figure,
    stem: str,
    directory: str | Path = "figures",
    formats: Sequence[str] = ("pdf", "png"),
    dpi: float = 150,
) -> list[Path]:
    """Save ``fig`` as ``directory/stem.<format>`` for each format, byte-reproducibly.

    Date and software stamps are removed from the metadata (PDF ``CreationDate`` and
    ``ModDate``, PNG ``Software``, SVG ``Date``, PS ``CreationDate``), SVG ids are
    salted with a fixed string, and a figure still under a layout engine is laid out
    once and frozen first (:func:`freeze_layout`), so saving the same figure twice, or
    the same plot built twice, gives identical bytes.

    Parameters
    ----------
    fig : Figure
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
            fig.savefig(path, format=fmt, dpi=dpi, metadata=_REPRODUCIBLE_METADATA.get(fmt), bbox_inches="tight",
                        pad_inches=0.03)
            written.append(path)
    return written

