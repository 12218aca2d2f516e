r"""Convergence of an SQP solve: KKT measures, cost and step length per iteration."""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..engine.checks import check_real
from .style import COLORS, LINESTYLES, freeze_layout, style_context

__all__ = ["plot_convergence"]

def _power_of_ten(value: float) -> str:
    """``value`` in LaTeX as :math:`10^{e}` when it is a power of ten, else :math:`m \\times 10^{e}`."""
    mantissa, exponent = f"{value:.0e}".split("e")
    return (f"10^{{{int(exponent)}}}" if mantissa == "1" else f"{mantissa}\\times 10^{{{int(exponent)}}}")


def _status_name(status: Any) -> str | None:
    """The name of a status given as a string or as an :class:`~enum.Enum` member."""
    if status is None:
        return None
    return str(getattr(status, "value", status))


def _series(result: Any) -> dict[str, np.ndarray]:
    """Per-iteration arrays of the history, with the final iterate appended when it is new.

    When the returned iterate is not in the history (:attr:`SQPResult.final_iterate_is_new
    <quadrotor_lib.engine.solver.SQPResult.final_iterate_is_new>`: the last step was taken), its KKT
    measures are appended as one more iteration (the final KKT residual is the larger of primal
    infeasibility, stationarity and complementarity, as in the solver's convergence test); after a failed line
    search or QP the final iterate is the last one in the history.
    """
    history = list(result.history or [])
    data = {
        "iteration": np.array([h.iteration for h in history], dtype=float),
        "cost": np.array([h.cost for h in history], dtype=float),
        "primal": np.array([h.primal_infeasibility for h in history], dtype=float),
        "stationarity": np.array([h.stationarity for h in history], dtype=float),
        "complementarity": np.array([h.complementarity for h in history], dtype=float),
        "kkt": np.array([h.kkt_residual for h in history], dtype=float),
        "step": np.array([h.step_length for h in history], dtype=float),
    }
    if result.final_iterate_is_new:
        primal, stat = float(result.primal_infeasibility), float(result.stationarity)
        comp = float(result.complementarity)
        it = data["iteration"]
        final = {"iteration": it[-1] + 1 if len(it) else 0, "cost": float(result.cost), "primal": primal,
                 "stationarity": stat, "complementarity": comp, "kkt": max(primal, stat, comp)}
        for key, value in final.items():
            data[key] = np.append(data[key], value)
    return data


def plot_convergence(
    result: Any,
    title: str | None = None,
    *,
    figsize: tuple[float, float] = (5.3, 4.8),
    floor: float = 1e-9,
) -> Figure:
    """Convergence of an SQP solve: KKT measures, cost and step length per iteration.

    Parameters
    ----------
    result : SQPResult
        Needs ``history`` (a list of :class:`~quadrotor_lib.engine.solver.SQPIteration` with
        ``iteration``, ``cost``, ``primal_infeasibility``, ``stationarity``, ``complementarity``,
        ``kkt_residual`` and ``step_length``), ``status``, ``iterations`` and the final
        ``cost``, ``primal_infeasibility``, ``stationarity`` and ``complementarity``. The final values are
        appended as one more iteration when they were measured at a new iterate (status
        ``"converged"`` or ``"max_iterations"``).
    title : str, optional
        Figure title; default names the status and the number of iterations.
    figsize : tuple of float
        Figure size in inches.
    floor : float
        Residuals below ``floor`` are drawn on it (a dotted line): under the solver's
        tolerance only rounding is left, whose last bits differ between CPUs, so the figure
        shows the bound instead of the noise.

    Returns
    -------
    Figure
        Three panels sharing the iteration axis: semilogy of the KKT residual (a wide
        pale band) with its three components on top of it, primal infeasibility, stationarity and
        complementarity (values below ``floor`` drawn at ``floor``), so the component that sets the
        residual stays visible inside the band; the cost; and the accepted step length.
    """
    d = _series(result)
    it = d["iteration"]
    status = _status_name(result.status)
    with style_context():
        fig, (ax_kkt, ax_cost, ax_step) = plt.subplots(
            3, 1, figsize=figsize, sharex=True, layout="constrained", height_ratios=(3.0, 2.0, 1.2)
        )
        floor = check_real(floor, "floor", minimum=0.0, strict=True)
        ax_kkt.axhline(floor, color="0.5", linestyle=":", linewidth=1.0, zorder=1,
                       label=f"floor ${_power_of_ten(floor)}$ (values below on it)")
        ax_kkt.semilogy(it, np.clip(d["kkt"], floor, None), color="0.75", linewidth=6.0, alpha=0.8,
                        solid_capstyle="round", label="KKT residual", zorder=2)
        components = (("primal infeasibility", d["primal"], "o"), ("stationarity", d["stationarity"], "s"),
                      ("complementarity", d["complementarity"], "^"))
        for k, (name, values, marker) in enumerate(components):
            ax_kkt.semilogy(
                it, np.clip(values, floor, None), color=COLORS[k], linestyle=LINESTYLES[k], marker=marker,
                markersize=3.5, label=name, zorder=3,
            )
        ax_kkt.set_ylabel("residual (inf-norm)")
        top = float(np.nanmax(np.clip(d["kkt"], floor, None), initial=floor))
        ax_kkt.set_ylim(top=top * 1e6)  # room above the data for the legend, so it hides no point
        ax_kkt.legend(loc="upper right", ncol=2)
        cost = d["cost"]
        positive = cost[np.isfinite(cost)]
        log_cost = positive.size > 0 and positive.min() > 0 and positive.max() / positive.min() > 100
        ax_cost.plot(it, cost, color=COLORS[0], marker="o", markersize=3.5)
        if log_cost:
            ax_cost.set_yscale("log")
        ax_cost.set_ylabel("cost")
        ax_step.plot(it[: len(d["step"])], d["step"], linestyle="none", marker="D", markersize=4, color=COLORS[1])
        ax_step.set_ylim(-0.05, 1.1)
        ax_step.set_yticks([0.0, 0.5, 1.0])
        ax_step.set_ylabel("step\nlength")
        ax_step.set_xlabel("SQP iteration")
        ax_step.xaxis.set_major_locator(MaxNLocator(integer=True))
        if title is None and status is not None:
            title = f"SQP: {status.replace('_', ' ')}, {result.iterations} iterations"
        if title:
            fig.suptitle(title)
        freeze_layout(fig)
    return fig
