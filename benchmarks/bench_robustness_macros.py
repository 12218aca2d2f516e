"""The report's macros of ``bench_robustness.py`` (``robustness_macros.tex``), from its summary and per-run rows."""

from __future__ import annotations

import numpy as np

from quadrotor_lib.viz import format_bound, format_fixed

__all__ = ["ALTITUDE_FLOOR", "CONSTANT_MARGIN", "FLOOR_SCALES", "backoff_label", "shifted_label", "study_macros"]

# An altitude floor for the Part-2 MPC (the Bonus's tightened soft bound, ``min_altitude``) below
# the plan's own dip: what it does to the excursions the controller could avoid.
ALTITUDE_FLOOR = -0.1
FLOOR_SCALES = (1.0, 2.5)
CONSTANT_MARGIN = "bonus constant margin b(1) on every knot"  # the study of the ramp's first step alone


def _floor_label(scale: float) -> str:
    return f"part2 push x{scale:g}, altitude floor {ALTITUDE_FLOOR:g} m"


def backoff_label(share: float) -> str:
    return f"bonus back-off for {share:g} of the push bound"


def shifted_label(phase: int, model: str) -> str:
    return f"bonus, pushes after steps {phase} mod 25, {model} model"


def study_macros(by: dict, sweep_rows: list[dict], per_run: list[dict], exc: list[dict], n_sweep: int,
                 lowest: float) -> dict[str, str]:
    """Every macro: ``by`` the summary rows by study, ``exc`` the excursion rows, ``lowest`` the plan's dip."""
    hardest = max(exc, key=lambda r: r["push_scale"])
    course = min(exc, key=lambda r: r["push_scale"])
    bonus_all = [by[k] for k in ("bonus", "bonus wrapped", "bonus guarantee", "bonus corner pushes")]
    scale_rows = {r["push_scale"]: r for r in sweep_rows if r["horizon"] == 50}
    macros = {
        "StudyRuns": str(int(float(by["part2"]["runs"]))),
        "StudyCompletion": f"{by['part2']['completed_pct']:.1f}",
        "StudyWrappedCompletion": f"{by['part2 wrapped']['completed_pct']:.1f}",
        "StudyWrappedMaxDu": format_bound(by["part2"]["max_du_wrapped_N"], 1e-6),
        "StudyBonusWrappedMaxDu": format_bound(by["bonus"]["max_du_wrapped_N"], 1e-6),
        "StudyMarginRuns": str(int(float(by[backoff_label(1.0)]["runs"]))),
        "StudyMarginFirstSeed": str(int(min(float(r["seed"]) for r in per_run if r["study"] == backoff_label(1.0)))),
        "StudyMarginLastSeed": str(int(max(float(r["seed"]) for r in per_run if r["study"] == backoff_label(1.0)))),
        "StudyBonusMaxMultiplier": f"{max(float(r['max_bound_multiplier']) for r in bonus_all):.3g}",
        "StudyBonusRuns": str(int(float(by["bonus"]["runs"]))),
        "StudyBonusCompletion": f"{by['bonus']['completed_pct']:.1f}",
        "StudyBonusWrappedCompletion": f"{by['bonus wrapped']['completed_pct']:.1f}",
        "StudyBonusMinAltitude": format_fixed(1e3 * by["bonus"]["min_altitude_m"], 0.1),
        "StudyBonusNominalMinAltitude": f"{1e3 * by['bonus nominal bound (no back-off)']['min_altitude_m']:.1f}",
        **_backoff_macros(by),
        "StudyConstantMarginMinAltitude": format_fixed(1e3 * by[CONSTANT_MARGIN]["min_altitude_m"], 0.1),
        "StudyConstantMarginCompletion": f"{by[CONSTANT_MARGIN]['completed_pct']:.1f}",
        "StudyBonusMedianStepMs": f"{by['bonus']['median_solve_ms']:.2f}",
        "StudyMedianStepMs": f"{by['part2']['median_solve_ms']:.2f}",
        "StudyRecoveryRunsPct": f"{by['part2']['runs_with_recovery_pct']:.1f}",
        "StudyRecoveryMeanSteps": f"{by['part2']['mean_recovery_steps']:.1f}",
        "StudyBonusRecoveryRunsPct": f"{by['bonus']['runs_with_recovery_pct']:.1f}",
        "StudyFaultCompletion": f"{by['part2 with 10% QP failures']['completed_pct']:.1f}",
        "StudyBonusFaultCompletion": f"{by['bonus with 10% QP failures']['completed_pct']:.1f}",
        "StudyBonusFaultRuns": str(int(float(by["bonus with 10% QP failures"]["runs"]))),
        "StudyBonusFaultMinAltitude": format_fixed(1e3 * by["bonus with 10% QP failures"]["min_altitude_m"], 0.1),
        "StudyBonusFaultUmin": f"{by['bonus with 10% QP failures']['u_min']:.2f}",
        "StudyBonusFaultUmax": f"{by['bonus with 10% QP failures']['u_max']:.2f}",
        "StudyGuaranteeRuns": str(int(float(by["bonus guarantee"]["runs"]))),
        "StudyGuaranteeCompletion": f"{by['bonus guarantee']['completed_pct']:.1f}",
        "StudyGuaranteeMinAltitude": format_fixed(1e3 * by["bonus guarantee"]["min_altitude_m"], 0.1),
        # how far the default Bonus's lowest altitude over its studies lies below zero (m), above rounding only
        "StudyBonusLowestDepthM": format_bound(-min(0.0, min(r["min_altitude_m"] for r in bonus_all + [
            by["bonus with 10% QP failures"]])), 1e-9),
        "StudyCornerRuns": str(int(float(by["bonus corner pushes"]["runs"]))),
        "StudyCornerCompletion": f"{by['bonus corner pushes']['completed_pct']:.1f}",
        "StudyCornerMinAltitude": format_fixed(1e3 * by["bonus corner pushes"]["min_altitude_m"], 0.1),
        "StudyBonusRms": f"{by['bonus']['mean_rms_tracking_m']:.4f}",
        "StudyBonusMaxTracking": f"{by['bonus']['max_tracking_m']:.3f}",
        "StudySweepRuns": str(int(float(scale_rows[max(scale_rows)]["runs"]))),
        "StudyHardestScale": f"{hardest['push_scale']:g}",
        "StudyHardestCompletion": f"{scale_rows[hardest['push_scale']]['completed_pct']:.1f}",
        "StudyHardestSettled": f"{scale_rows[hardest['push_scale']]['settled_pct']:.1f}",
        "StudyScaleTwoCompletion": f"{scale_rows[2.0]['completed_pct']:.1f}",
        "StudyScaleOneHalfCompletion": f"{scale_rows[1.5]['completed_pct']:.1f}",
        "StudyHardestDeepest": f"{hardest['worst_deepest_m']:.2f}",
        "StudyHardestWorstSeed": str(hardest["worst_seed"]),
        "StudyHardestWorstAtPush": f"{hardest['worst_at_push_m']:.2f}",
        "StudyHardestWorstDrop": f"{hardest['worst_drop_m']:.2f}",
        "StudyHardestWorstLeastDrop": f"{hardest['worst_least_drop_m']:.2f}",
        "StudyHardestBound": f"{hardest['push_only_bound_m']:.3f}",
        "StudyHardestBeyondBound": str(hardest["runs_beyond_bound"]),
        "StudyHardestMedianDeepest": f"{hardest['median_deepest_m']:.2f}",
        "StudyHardestInverted": str(hardest["inverted_at_push"]),
        "StudyHardestMedianExcess": f"{hardest['median_excess_m']:.2f}",
        "StudyCourseBound": f"{course['push_only_bound_m']:.3f}",
        "StudyCourseBeyondBound": str(course["runs_beyond_bound"]),
        "StudyCourseRuns": str(course["runs"]),
        "StudyPlanLowest": f"{lowest:.3f}",
        "StudyCourseMedianDeepest": f"{course['median_deepest_m']:.3f}",
    }
    macros.update(_floor_macros(by, scale_rows, per_run, n_sweep))
    macros.update(_push_model_macros(by))
    words = {10: "Ten", 25: "TwentyFive", 50: "Fifty", 100: "Hundred"}
    for r in sweep_rows:  # the horizon sweep at the course pushes
        if r["push_scale"] == 1.0 and int(r["horizon"]) in words:
            word = words[int(r["horizon"])]
            macros[f"StudyHorizon{word}RmsMm"] = f"{1e3 * r['mean_rms_tracking_m']:.1f}"
            macros[f"StudyHorizon{word}MedianMs"] = f"{r['median_solve_ms']:.2f}"
            macros[f"StudyHorizon{word}Settled"] = f"{r['settled_pct']:.1f}"
    return macros


def _backoff_macros(by: dict) -> dict[str, str]:
    """The lowest altitude and completion of the back-off scale rows (half: ``Half``; 0.75: ``ThreeQuarter``; ...)."""
    words = {0.5: "Half", 0.75: "ThreeQuarter", 0.9: "NineTenth", 1.0: "Full"}
    out = {}
    for share, word in words.items():
        row = by[backoff_label(share)]
        out[f"StudyBackoff{word}MinAltitude"] = format_fixed(1e3 * row["min_altitude_m"], 0.1)
        out[f"StudyBackoff{word}Completion"] = f"{row['completed_pct']:.1f}"
    return out


def _floor_macros(by: dict, scale_rows: dict, per_run: list[dict], n_sweep: int) -> dict[str, str]:
    """The altitude-floor rows against the runs of the same seeds without the floor."""
    def deepest(study, scale=None):
        return np.array([float(r["deepest_below_start"]) for r in per_run if r["study"] == study
                         and (scale is None or float(r["push_scale"]) == scale) and float(r["seed"]) < n_sweep])

    macros = {"StudyFloorM": f"{ALTITUDE_FLOOR:g}"}
    for scale, word in zip(FLOOR_SCALES, ("Course", "Hard"), strict=True):
        base, floor = scale_rows[scale], by[_floor_label(scale)]
        base_runs = deepest("part2") if scale == 1.0 else deepest("sweep", scale)
        macros.update({
            f"StudyFloor{word}Scale": f"{scale:g}",
            f"StudyFloor{word}Deepest": f"{floor['deepest_below_start_m']:.3f}",
            f"StudyFloor{word}MedianDeepest": f"{np.median(deepest(_floor_label(scale))):.3f}",
            f"StudyFloor{word}Settled": f"{floor['settled_pct']:.1f}",
            f"StudyFloor{word}Rms": f"{floor['mean_rms_tracking_m']:.3f}",
            f"StudyNoFloor{word}Deepest": f"{base['deepest_below_start_m']:.3f}",
            f"StudyNoFloor{word}MedianDeepest": f"{np.median(base_runs):.3f}",
            f"StudyNoFloor{word}Settled": f"{base['settled_pct']:.1f}",
            f"StudyNoFloor{word}Rms": f"{base['mean_rms_tracking_m']:.3f}",
        })
    return macros


def _push_model_macros(by: dict) -> dict[str, str]:
    """The default (unknown-instant) Bonus against the course-schedule one: cost, guarantee, shifted pushes."""
    schedule, default = by["bonus, course-schedule model"], by["bonus"]
    macros = {
        "StudyScheduleRms": f"{schedule['mean_rms_tracking_m']:.4f}",
        "StudyUnknownCostPct": f"{100 * (default['mean_rms_tracking_m'] / schedule['mean_rms_tracking_m'] - 1):.1f}",
        "StudyScheduleMinAltitude": format_fixed(1e3 * schedule["min_altitude_m"], 0.1),
        "StudyScheduleCompletion": f"{schedule['completed_pct']:.1f}",
        "StudyScheduleGuaranteeRuns": str(int(float(by["bonus guarantee, course-schedule model"]["runs"]))),
        "StudyScheduleGuaranteeMinAltitude": format_fixed(
            1e3 * by["bonus guarantee, course-schedule model"]["min_altitude_m"], 0.1),
        "StudyScheduleGuaranteeCompletion": f"{by['bonus guarantee, course-schedule model']['completed_pct']:.1f}",
        "StudyScheduleCornerMinAltitude": format_fixed(
            1e3 * by["bonus corner pushes, course-schedule model"]["min_altitude_m"], 0.1),
        "StudyScheduleFaultMinAltitude": format_fixed(
            1e3 * by["bonus with 10% QP failures, course-schedule model"]["min_altitude_m"], 0.1),
        "StudyBonusBackendPerMille": f"{default['backend_steps_per_mille']:.2f}",
        "StudyBonusSaturatedPerMille": f"{default['saturated_steps_per_mille']:.2f}",
        "StudyBonusPninetyNineMs": f"{default['p99_solve_ms']:.2f}",
        "StudyPninetyNineMs": f"{by['part2']['p99_solve_ms']:.2f}",
        "StudyBonusMaxStepMs": f"{default['max_solve_ms']:.1f}",
        "StudyMaxStepMs": f"{by['part2']['max_solve_ms']:.1f}",
    }
    shifted = [k for k in by if k.startswith("bonus, pushes after steps")]
    phases = sorted({int(k.split()[4]) for k in shifted})
    macros["StudyShiftedPhases"] = ", ".join(map(str, phases[:-1])) + f" and {phases[-1]}" if phases else "--"
    for model, word in (("course schedule", "Schedule"), ("unknown instants", "Unknown")):
        rows = [by[k] for k in shifted if k.endswith(f"{model} model")]
        macros[f"StudyShifted{word}MinAltitude"] = format_fixed(1e3 * min(r["min_altitude_m"] for r in rows), 0.1)
        macros[f"StudyShifted{word}Completion"] = f"{min(r['completed_pct'] for r in rows):.1f}"
        macros[f"StudyShifted{word}Runs"] = str(int(float(rows[0]["runs"])))
    return macros
