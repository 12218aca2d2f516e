r"""The six states and two thrusts of a trajectory against time, one panel each."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..course.model import NU, NX, QuadrotorParams, check_params
from .arrays import check_time_major
from .style import (
    BOUND_STYLE,
    COLORS,
    PUSH_STYLE,
    REFERENCE_STYLE,
    control_label,
    freeze_layout,
    state_label,
    style_context,
)

__all__ = ["plot_plan", "plot_states_controls"]

#: State indices of the pushed components (v_x, v_y, omega), in the order of ``pushes`` columns.
PUSHED_PANELS = (1, 3, 5)
#: Colour of the push arrows (black: distinct from the curves and from the push-instant lines).
PUSH_ARROW_COLOR = "black"


def _steps(t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knots and values for a ``steps-post`` line that also shows the last held interval."""
    n = min(len(values), len(t))
    if len(t) > n:
        return t[: n + 1], np.concatenate([values[:n], values[n - 1 : n]])
    return t[:n], values[:n]


def plot_states_controls(
    t: np.ndarray | None,
    x: np.ndarray,
    u: np.ndarray | None,
    *,
    reference: np.ndarray | None = None,
    u_ref: np.ndarray | None = None,
    params: QuadrotorParams | None = None,
    push_times: Sequence[float] | None = None,
    title: str | None = None,
    label: str = "trajectory",
    reference_label: str = "reference",
    pushes: np.ndarray | None = None,
    figsize: tuple[float, float] = (10.0, 7.8),
    font_size: float | None = None,
) -> Figure:
    """Grid of the six states and the two rotor thrusts against time.

    Parameters
    ----------
    t : ndarray, shape (T+1,), or None
        Times of the states in s; ``None`` means ``k * params.dt``.
    x : ndarray, shape (T+1, 6)
        States :math:`[p_x, v_x, p_y, v_y, \\theta, \\omega]`, time-major.
    u : ndarray, shape (T, 2), or None
        Rotor thrusts, drawn as steps held over each interval ``[t_k, t_{k+1})`` (the
        last value is held to ``t[-1]``).
    reference : ndarray, shape (N+1, 6), optional
        Reference states, dashed, sampled on the same time grid and drawn over the times
        common with ``x``.
    u_ref : ndarray, shape (N, 2), optional
        Reference thrusts, dashed steps.
    params : QuadrotorParams, optional
        Source of the thrust bounds (dotted lines) and of ``dt`` when ``t`` is None.
    push_times : sequence of float, optional
        Instants in s of external pushes, drawn as thin vertical lines on every panel.
    title : str, optional
        Figure title.
    label : str
        Legend entry of the trajectory.
    reference_label : str
        Legend entry of ``reference`` and ``u_ref`` (e.g. "plan" when the reference is a plan).
    pushes : ndarray, shape (T, 3), optional
        Pushes :math:`(\\Delta v_x, \\Delta v_y, \\Delta\\omega)` added to ``x[k+1]`` (e.g.
        :attr:`~quadrotor_lib.course.simulator.Flight.pushes`; zero rows without a push), drawn as
        arrows of that length on the :math:`v_x`, :math:`v_y` and :math:`\\omega` panels at
        ``t[k+1]``, ending at the pushed state.
    figsize : tuple of float
        Figure size in inches.
    font_size : float, optional
        Base font size in points; by default scaled with the figure width so the text
        is 9 pt when the figure is printed 16 cm wide.

    Returns
    -------
    Figure
        Eight axes (rows :math:`p_x, v_x`; :math:`p_y, v_y`; :math:`\\theta, \\omega`;
        :math:`u_1, u_2`) sharing the time axis, and one figure legend below them.

    Raises
    ------
    ValueError
        If an array is not time-major with 6 (states) or 2 (controls) columns, or ``x``
        and ``t`` hold no sample.
    """
    p = check_params(params)
    X = check_time_major(x, NX, "x")
    U = None if u is None else check_time_major(u, NU, "u")
    R = None if reference is None else check_time_major(reference, NX, "reference")
    UR = None if u_ref is None else check_time_major(u_ref, NU, "u_ref")
    if t is None:
        t = np.arange(len(X)) * p.dt
    t = np.asarray(t, dtype=float).ravel()
    n = min(len(t), len(X))
    if n < 1:
        raise ValueError("x and t must hold at least one sample")
    if font_size is None:
        font_size = max(9.0, round(9.0 * figsize[0] / 6.3, 1))

    with style_context(font_size):
        fig, axes = plt.subplots(4, 2, figsize=figsize, sharex=True, layout="constrained")
        handles: dict[str, Any] = {}
        names = (label, reference_label)
        _state_panels(axes, t[:n], X[:n], R, handles, names=names)
        _thrust_panels(axes, t, (U, UR), p, handles, names=names)
        if pushes is not None:
            _push_arrows(axes, t[:n], X[:n], check_time_major(pushes, len(PUSHED_PANELS), "pushes"), handles)
        for ax in axes.flat:
            for k, tp in enumerate(() if push_times is None else np.ravel(push_times)):
                h = ax.axvline(float(tp), **PUSH_STYLE, label="push instant" if k == 0 else None)
                handles.setdefault("push instant", h)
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


def _state_panels(axes: np.ndarray, t: np.ndarray, X: np.ndarray, R: np.ndarray | None, handles: dict[str, Any], *,
                  names: tuple[str, str]) -> None:
    """The six state panels: ``X`` over ``t`` and the reference ``R`` (dashed) over the times common with ``t``;
    ``names``: the legend entries of the trajectory and of the reference."""
    for i in range(NX):
        ax = axes[i // 2, i % 2]
        (h,) = ax.plot(t, X[:, i], color=COLORS[0], label=names[0])
        handles.setdefault(names[0], h)
        if R is not None:
            m = min(len(R), len(t))
            (h,) = ax.plot(t[:m], R[:m, i], **REFERENCE_STYLE, label=names[1])
            handles.setdefault(names[1], h)
        ax.set_ylabel(state_label(i))


def _thrust_panels(axes: np.ndarray, t: np.ndarray, thrusts: tuple, p: QuadrotorParams, handles: dict[str, Any], *,
                   names: tuple[str, str]) -> None:
    """The two thrust panels: ``thrusts`` ``(U, U_ref)`` (either None) as held steps, and the thrust bounds."""
    for j in range(NU):
        ax = axes[3, j]
        for values, style, name in zip(thrusts, ({"color": COLORS[0]}, REFERENCE_STYLE), names, strict=True):
            if values is not None and len(values):
                tt, vv = _steps(t, values[:, j])
                (h,) = ax.plot(tt, vv, drawstyle="steps-post", **style, label=name)
                handles.setdefault(name, h)
        for bound in (p.u_min, p.u_max):
            h = ax.axhline(bound, **BOUND_STYLE, label="thrust bounds")
        handles.setdefault("thrust bounds", h)
        span = p.u_max - p.u_min
        ax.set_ylim(p.u_min - 0.06 * span, p.u_max + 0.06 * span)
        ax.set_ylabel(control_label(j))


def _push_arrows(axes: np.ndarray, t: np.ndarray, X: np.ndarray, W: np.ndarray, handles: dict[str, Any]) -> None:
    """Arrows of the pushes ``W`` (rows added to ``X[k+1]``) on the pushed panels, ending at the pushed state."""
    for k in np.flatnonzero(np.any(W[: len(X) - 1] != 0.0, axis=1)):
        for c, i in enumerate(PUSHED_PANELS):
            if W[k, c] != 0.0:
                axes[i // 2, i % 2].annotate(
                    "", xy=(t[k + 1], X[k + 1, i]), xytext=(t[k + 1], X[k + 1, i] - W[k, c]),
                    arrowprops={"arrowstyle": "-|>", "color": PUSH_ARROW_COLOR, "linewidth": 1.6,
                                "shrinkA": 0.0, "shrinkB": 0.0, "mutation_scale": 10},
                    zorder=5,
                )
    if np.any(W != 0.0):
        handles.setdefault("push $(\\Delta v_x, \\Delta v_y, \\Delta\\omega)$",
                           plt.Line2D([], [], color=PUSH_ARROW_COLOR, marker="^", markersize=6, linewidth=1.6))


def plot_plan(result: Any, problem: Any, params: QuadrotorParams | None = None, *, title: str | None = None,
              label: str = "plan", reference_label: str = "geometric reference") -> Figure:
    """:func:`plot_states_controls` of a plan (an :class:`~quadrotor_lib.SQPResult`) against time, with its
    problem's state and control references."""
    p = check_params(params)
    t = np.arange(problem.horizon + 1) * p.dt
    return plot_states_controls(t, result.states, result.controls, reference=problem.x_ref,
                                reference_label=reference_label, u_ref=problem.u_ref, params=p, title=title,
                                label=label)

