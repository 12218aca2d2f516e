r"""Figures of the notebooks' studies: the thrusts of an aggressive plan on its bounds, the RTI feedback gains,
the recovery mode under hard pushes, harder pushes over seeds, and the Bonus altitude near the ground."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from .macros import format_fixed
from .style import COLORS, control_label

__all__ = ["plot_active_thrusts", "plot_altitudes", "plot_gains", "plot_push_sweep", "plot_recovery"]


def plot_active_thrusts(aggressive, nominal, active: np.ndarray, params, *, label: str, nominal_label: str,
                        window: tuple[float, float] = (0.8, 3.0)) -> Figure:
    """The thrusts of the ``aggressive`` plan (a solve result) over those of the ``nominal`` one, with the
    knots where ``active`` (+1 upper, -1 lower, per thrust) says a bound holds them."""
    tu = np.arange(len(aggressive.controls)) * params.dt
    fig, axes = plt.subplots(2, 1, figsize=(6.3, 3.6), sharex=True, layout="constrained")
    for j, ax in enumerate(axes):
        ax.step(tu, aggressive.controls[:, j], where="post", color=COLORS[0], label=label)
        ax.step(tu, nominal.controls[:, j], where="post", color="0.6", linewidth=0.9, label=nominal_label)
        for sign, marker in ((1, "v"), (-1, "^")):
            k = np.flatnonzero(active[:, j] == sign)
            ax.plot(tu[k], aggressive.controls[k, j], marker, color=COLORS[1], markersize=3.5, linestyle="",
                    label="on a bound (nonzero bound multiplier)" if (j, sign) == (0, 1) else None)
        ax.axhline(params.u_min, color="0.3", linestyle=":", linewidth=0.8)
        ax.axhline(params.u_max, color="0.3", linestyle=":", linewidth=0.8)
        ax.set_ylabel(control_label(j))
        ax.set_xlim(*window)
    axes[-1].set_xlabel("$t$ [s]")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside upper center", ncols=3, fontsize=8)
    return fig


def plot_gains(t: np.ndarray, record) -> Figure:
    """The RTI feedback gains of a :class:`~quadrotor_lib.course.experiments.GainRecord` against time, one panel
    per unit (positions, velocities, angle, rate), shaded where a thrust sits on a bound."""
    collective, differential, saturated = record.collective, record.differential, record.saturated
    panels = (("position gains [N/m]",
               ((collective, 0, "+", "p_x"), (collective, 2, "+", "p_y"), (differential, 0, "-", "p_x"))),
              ("velocity gains [N s/m]", ((collective, 3, "+", "v_y"), (differential, 1, "-", "v_x"))),
              ("angle gains [N/rad]", ((collective, 4, "+", "\\theta"), (differential, 4, "-", "\\theta"))),
              ("rate gain [N s/rad]", ((differential, 5, "-", "\\omega"),)))
    fig, axes = plt.subplots(2, 2, figsize=(6.4, 3.9), sharex=True, layout="constrained")
    for ax, (ylabel, curves) in zip(axes.flat, panels, strict=True):
        for gain, j, sign, name in curves:
            ax.plot(t, gain[:, j], label=f"$\\partial(u_1{sign}u_2)/\\partial {name}$")
        ax.fill_between(t, 0, 1, where=saturated, transform=ax.get_xaxis_transform(), color="0.85", step="post",
                        linewidth=0)  # shaded: a thrust on a bound
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=9, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncols=3, frameon=False,
                  handlelength=1.2, columnspacing=0.8)  # above the panel, off the data
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    return fig


def plot_recovery(comparison) -> Figure:
    """Altitude against time and the paths of a :class:`~quadrotor_lib.course.experiments.RecoveryComparison`,
    the recovery mode's steps shaded."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(6.4, 2.6), constrained_layout=True)
    for f, label in ((comparison.tracking, "tracking weights only"), (comparison.recovery, "with the recovery mode")):
        ax1.plot(f.t, f.states[:, 2], label=label)
        ax2.plot(f.states[:, 0], f.states[:, 2], label=label)
    low = min(comparison.deepest)
    ax1.fill_between(comparison.recovery.t[:-1], low, 0.0, where=comparison.recovering, step="post", color="C1",
                     alpha=0.15, label="recovery mode on")
    ax1.set(xlabel="time [s]", ylabel="altitude $p_y$ [m]")
    ax2.set(xlabel="$p_x$ [m]", ylabel="$p_y$ [m]", aspect="equal")
    ax1.legend(fontsize=7.5, loc="lower left")
    return fig


def plot_push_sweep(records: Sequence, scales: Sequence[float]) -> Figure:
    """Per push scale: the share of loops completed and settled, the deepest point below the start; and the drop
    after the push before each run's lowest point against the least any controller could lose."""
    rate = [np.mean([r.completed for r in records if r.push_scale == s]) for s in scales]
    settled = [np.mean([r.settled for r in records if r.push_scale == s]) for s in scales]
    deepest = [min(r.deepest_below_start for r in records if r.push_scale == s) for s in scales]
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(9.0, 2.6), constrained_layout=True)
    ax1.plot(scales, 100 * np.array(rate), "o-", label="loop completed")
    ax1.plot(scales, 100 * np.array(settled), "s--", label="settled at 10 s")
    ax1.set(xlabel="push scale $s$", ylabel="runs [%]", ylim=(0, 105))
    ax1.legend(fontsize=8)
    ax2.plot(scales, deepest, "o-")
    ax2.set(xlabel="push scale $s$", ylabel="lowest altitude $p_y$ [m]")
    pushed = [r for r in records if np.isfinite(r.drop_after_push)]
    points = ax3.scatter([r.least_drop_after_push for r in pushed], [r.drop_after_push for r in pushed],
                         c=[r.push_scale for r in pushed], s=12)
    fig.colorbar(points, ax=ax3, label="push scale $s$")
    top = max(r.least_drop_after_push for r in pushed)
    ax3.plot([0, top], [0, top], "k-", linewidth=0.8)
    ax3.set(xlabel="least possible drop [m]", ylabel="drop after the push [m]")
    return fig


def plot_altitudes(t: np.ndarray, plan_altitude: np.ndarray, flights: Mapping, *, plan_label: str,
                   ylim: tuple[float, float] = (-0.05, 0.15)) -> Figure:
    """Altitude near the ground: the plan's and each flight's (labelled with its lowest point in mm)."""
    fig, ax = plt.subplots(figsize=(6.4, 2.5), layout="constrained")
    ax.plot(t, plan_altitude, "k--", label=plan_label)
    for k, f in flights.items():
        low = format_fixed(1e3 * f.states[:, 2].min(), 0.1).replace("-", "\N{MINUS SIGN}")  # typeset minus
        ax.plot(t, f.states[:, 2], label=f"MPC, {k}: min {low} mm")
    ax.axhline(0.0, color="0.5", linewidth=0.8)
    ax.set(xlabel="time $t$ [s]", ylabel="altitude $p_y$ [m]", ylim=ylim)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside upper center", ncols=2, fontsize=9)  # off the data
    return fig
