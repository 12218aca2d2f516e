r"""The report's numbers of Part 2 (``part2_macros.tex``) from the notebook's flights and studies."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..course.experiments import GainRecord, RecoveryComparison, thrust_jumps
from ..course.metrics import CLOSURE_TOL, ROTATION_TOL, loop_metrics
from ..course.mpc import MPCController
from ..course.mpc_settings import RecoveryMode
from ..course.robustness import summarize
from ..course.simulator import Flight
from ..viz import format_bound, write_macros

__all__ = ["part2_outputs"]


def _flight_macros(mpc: MPCController, flight: Flight, *, calm: Flight, open_loop: Flight, plan) -> dict:
    """The disturbed run, the undisturbed one and the open-loop replay."""
    ref = mpc.reference_states[: len(flight.states)]
    m, mo = loop_metrics(flight.states, ref), loop_metrics(open_loop.states, ref)
    return {
        "PartTwoRotation": f"{m.rotation:.3f}", "PartTwoMaxRotation": f"{m.max_rotation:.3f}",
        "PartTwoClosure": f"{m.closure_error:.2g}", "PartTwoMaxErr": f"{m.max_tracking_error:.3f}",
        "PartTwoRmsErr": f"{m.rms_tracking_error:.3f}", "PartTwoFinalErr": f"{m.final_position_error:.3f}",
        "PartTwoFailures": mpc.stats.failures,
    }, {
        "PartTwoCalmDev": format_bound(np.abs(calm.states - plan.states).max(), 1e-6),
        "PartTwoCalmDu": format_bound(np.abs(calm.controls - plan.controls).max(), 1e-6),
        "PartTwoOpenCompleted": "yes" if mo.completed else "no",
        "PartTwoOpenFinalErr": f"{mo.final_position_error:.2f}",
        "PartTwoOpenMaxErr": f"{mo.max_tracking_error:.2f}", "PartTwoOpenRotation": f"{mo.rotation:.2f}",
    }


def _variant_macros(flight: Flight, gains: GainRecord, *, converged: Flight, wrapped: Flight, params) -> dict:
    """Thrusts on a bound, the feedback gains, the chatter against the converged SQP, the wrapped angle."""
    collective, differential = gains.collective, gains.differential
    return {
        "PartTwoSaturatedSteps": int(gains.saturated.sum()), "PartTwoSteps": len(flight.controls),
        "PartTwoHoverGainPy": f"{collective[10, 2]:.1f}", "PartTwoHoverGainTheta": f"{differential[10, 4]:.1f}",
        "PartTwoMaxGainTheta": f"{np.nanmax(np.abs(differential[:, 4])):.1f}",
        "PartTwoRtiJumps": thrust_jumps(flight.controls, params),
        "PartTwoSqpJumps": thrust_jumps(converged.controls, params),
        "PartTwoRtiSqpMaxDu": f"{np.abs(flight.controls - converged.controls).max():.2f}",
        "PartTwoWrappedMaxDu": format_bound(np.abs(wrapped.controls - flight.controls).max(), 1e-9, ".0e"),
    }


def _setting_macros(mpc: MPCController, flight: Flight, *, pushes, unlifted: Flight, params) -> dict:
    """The controller's settings, the push model and the run without the angle lift."""
    steps = len(flight.controls)
    mu = loop_metrics(unlifted.states, mpc.reference_states[: steps + 1])
    return {
        "PartTwoMinUsed": f"{flight.controls.min():.2f}", "MpcHorizon": mpc.horizon,
        "MpcHorizonSeconds": f"{mpc.horizon * params.dt:g}", "MpcQ": ", ".join(f"{q:g}" for q in mpc.weights.q),
        "MpcR": f"{mpc.weights.r[0]:g}", "RotationTol": f"{ROTATION_TOL:g}", "ClosureTol": f"{CLOSURE_TOL:g}",
        "PushBound": f"{pushes.bound_array[0]:g}",
        "PushPeriod": pushes.period,
        "PartTwoSimSeconds": f"{steps * params.dt:g}", "PartTwoUnliftedTurns": f"{mu.rotation / (2 * np.pi):.1f}",
        "PartTwoUnliftedMinAlt": f"{mu.min_altitude:.2f}", "PartTwoMaxUsed": f"{flight.controls.max():.2f}",
    }


def _recovery_macros(hard: RecoveryComparison, course_steps: int) -> dict:
    """The hard-push comparison and the recovery mode's settings."""
    deep_trk, deep_rec = hard.deepest
    return {
        "PartTwoHardSeed": hard.seed, "PartTwoHardScale": f"{hard.scale:g}",
        "PartTwoHardDeepestTracking": f"{deep_trk:.2f}", "PartTwoHardDeepestRecovery": f"{deep_rec:.2f}",
        "PartTwoHardRecoverySteps": int(hard.recovering.sum()), "PartTwoCourseRecoverySteps": course_steps,
        "RecoveryEnter": f"{RecoveryMode().enter:g}", "RecoveryLeave": f"{RecoveryMode().leave:g}",
        "RecoveryScale": f"{RecoveryMode().attitude_scale:g}",
        "RecoveryBoundScale": f"{RecoveryMode().bounded_attitude_scale:g}",
    }


def part2_outputs(directory: str | Path, mpc: MPCController, flight: Flight, *, seed: int, plan, runs: dict,
                  gains: GainRecord, hard: RecoveryComparison, study: list, frames, poster_step: int, pushes,
                  course_recovery_steps: int, params) -> dict[str, str]:
    """Write ``part2_macros.tex`` to ``directory`` and return its macros.

    ``mpc`` flew ``flight`` (seed ``seed``) tracking ``plan``; ``runs`` holds the other flights of the notebook:
    ``"calm"`` (no pushes), ``"open_loop"`` (the plan replayed), ``"converged"`` (SQP mode), ``"wrapped"`` (a
    wrapped angle measurement) and ``"unlifted"`` (wrapped, not lifted); ``study`` the records of the short
    robustness study, ``frames`` the report's copy of the animation (its poster at ``poster_step``);
    ``course_recovery_steps`` the steps in recovery mode of the course run.
    """
    tracking, replay = _flight_macros(mpc, flight, calm=runs["calm"], open_loop=runs["open_loop"], plan=plan)
    summary = summarize(study)
    macros = {"PartTwoSeed": seed, **tracking, "PartTwoNotebookRuns": summary["runs"],
              "PartTwoNotebookRate": f"{100 * summary['completion_rate']:.0f}", **replay,
              **_variant_macros(flight, gains, converged=runs["converged"], wrapped=runs["wrapped"], params=params),
              **frames.macros("PartTwo", poster_step=poster_step),
              **_setting_macros(mpc, flight, pushes=pushes, unlifted=runs["unlifted"], params=params),
              **_recovery_macros(hard, course_recovery_steps)}
    write_macros(Path(directory) / "part2_macros.tex", macros, header="notebooks/part2_mpc.ipynb")
    return macros
