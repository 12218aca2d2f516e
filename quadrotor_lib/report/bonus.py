r"""The report's numbers of the Bonus (``bonus_macros.tex``) from the notebook's plans, flights and study."""

from __future__ import annotations

from pathlib import Path

from ..course.experiments import BoundActivity
from ..course.metrics import loop_metrics
from ..course.model import QuadrotorParams
from ..course.mpc import MPCController
from ..course.mpc_settings import MPCSettings
from ..viz import format_fixed, write_macros

__all__ = ["bonus_outputs"]


def _mm(altitude: float) -> str:
    """An altitude in mm at 0.1 mm resolution (the figures' and the robustness table's)."""
    return format_fixed(1e3 * altitude, 0.1)


def _plan_macros(free, bounded, problem, activity: BoundActivity) -> dict:
    mf, mbd = loop_metrics(free.states, problem.x_ref), loop_metrics(bounded.states, problem.x_ref)
    return {"BonusFreeMinAlt": _mm(mf.min_altitude), "BonusPlanMinAlt": _mm(mbd.min_altitude),
            "BonusPlanCost": f"{bounded.cost:.2f}", "BonusFreeCost": f"{free.cost:.2f}",
            "BonusPlanIterations": bounded.iterations, "BonusActiveKnots": activity.knots.size}


def _flight_macros(mpc: MPCController, flights: dict, activity: BoundActivity) -> dict:
    pushed = flights["pushed"]
    mb = loop_metrics(pushed.states, mpc.reference_states[: len(pushed.states)])
    return {
        "BonusUndisturbedMinAlt": _mm(flights["calm"].states[:, 2].min()), "BonusPushMinAlt": _mm(mb.min_altitude),
        "BonusNominalPushMinAlt": _mm(flights["nominal bound (b = 0)"].states[:, 2].min()),
        "BonusBackoffCm": f"{100 * mpc.backoff[1]:.0f}", "BonusPushCompleted": "yes" if mb.completed else "no",
        "BonusActiveLoopKnots": int(activity.in_loop.sum()), "BonusActiveHoverKnots": int((~activity.in_loop).sum()),
        "BonusMaxMultiplier": f"{activity.max_multiplier:.1f}",
        "BonusSlackPenalty": f"{MPCSettings().slack_penalty:.0e}",
        "BonusHalfPushMinAlt": _mm(flights["back-off for half the push bound"].states[:, 2].min()),
    }


def bonus_outputs(directory: str | Path, free, bounded, problem, *, mpc: MPCController, activity: BoundActivity,
                  flights: dict, study: list, frames, poster_step: int, params: QuadrotorParams) -> dict:
    """Write ``bonus_macros.tex`` to ``directory`` and return its macros.

    ``free`` and ``bounded`` are the plans without and with :math:`p_y \\ge 0` (``problem``), ``activity`` where
    the bound is active; ``mpc`` the robust controller of ``bounded``; ``flights``: ``"calm"`` (no pushes),
    ``"pushed"`` (the course pushes) and the altitude comparison's ``"nominal bound (b = 0)"`` and ``"back-off
    for half the pushes"``; ``study`` the records of the short study; ``frames`` the report's copy of the
    animation (poster at ``poster_step``).
    """
    h, lowest = mpc.headroom, min(r.min_altitude for r in study)
    macros = {**_plan_macros(free, bounded, problem, activity), **_flight_macros(mpc, flights, activity),
              **frames.macros("Bonus", poster_step=poster_step), "BonusNotebookRuns": len(study),
              "BonusArHover": f"{2 * params.u_max / params.mass - params.gravity:.1f}",
              "BonusAr": f"{mpc.recovery:.2f}",
              "BonusDifferential": f"{h.differential:.2f}", "BonusAttitudeError": f"{h.attitude_error:.2f}",
              "BonusRecoverySteps": str(h.recovery_steps),
              "BonusBackoffFirst": f"{mpc.backoff[1]:.2f}", "BonusBackoff": f"{mpc.backoff[-1]:.3f}",
              "BonusNotebookLowest": _mm(lowest)}
    write_macros(Path(directory) / "bonus_macros.tex", macros, header="notebooks/bonus_positive_altitude.ipynb")
    return macros
