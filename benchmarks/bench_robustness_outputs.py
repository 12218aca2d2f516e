"""The outputs of ``bench_robustness.py``: tables (Markdown, LaTeX, CSV), macros, and ``replot`` from the CSVs."""

from __future__ import annotations

import json
from pathlib import Path

import bench_common as bc
import numpy as np
from bench_robustness_plots import plot_bonus_altitude, plot_excursions, plot_sweep, push_only_bound

from quadrotor_lib.looping import solve_looping
from quadrotor_lib.viz import format_bound, format_fixed

# An altitude floor for the Part-2 MPC (the Bonus's tightened soft bound, ``min_altitude``) below
# the plan's own dip: what it does to the excursions the controller could avoid.
ALTITUDE_FLOOR = -0.1
FLOOR_SCALES = (1.0, 2.5)


def _floor_label(scale: float) -> str:
    return f"part2 push x{scale:g}, altitude floor {ALTITUDE_FLOOR:g} m"


COLUMNS = [
    ("runs", "runs", "{:d}"),
    ("completed_pct", "loop completed [%]", "{:.1f}"),
    ("settled_pct", "settled at 10 s [%]", "{:.1f}"),
    ("deepest_below_start_m", "deepest below start [m]", "{:.3f}"),
    ("min_altitude_m", "min altitude [m]", "{:.4f}"),
    ("max_final_error_m", "max final position error [m]", "{:.3f}"),
    ("mean_rms_tracking_m", "mean RMS tracking error [m]", "{:.3f}"),
    ("median_solve_ms", "median step [ms]", "{:.2f}"),
    ("p99_solve_ms", "p99 step [ms]", "{:.2f}"),
    ("qp_failures", "QP failures", "{:d}"),
    ("runs_with_recovery_pct", "runs entering recovery mode [%]", "{:.1f}"),
    ("u_min", "min thrust [N]", "{:.2f}"),
    ("u_max", "max thrust [N]", "{:.2f}"),
]


def _cell(row: dict, key: str, spec: str) -> str:
    v = row[key]
    if spec == "{:d}":
        return spec.format(int(float(v)))
    text = spec.format(float(v))
    return spec.format(0.0) if float(text) == 0.0 else text  # no "-0.000" for a value that rounds to zero


def plan_lowest(plan_states: np.ndarray) -> float:
    """Lowest altitude of the Part-2 plan below its start (it dips a little at the loop's bottom)."""
    y = plan_states[:, 2]
    return float(y.min() - y[0])


def excursion_rows(per_run: list[dict], lowest: float) -> list[dict]:
    """Per push scale (Part 2, N = 50): the deepest points against what a single push can explain.

    *Single-push bound*: the altitude a push costs a controller that answers at once with
    full upward thrust (:func:`push_only_bound`); a run deeper than the plan's own lowest
    point ``lowest`` minus that bound was pushed further down by the closed loop. For the
    deepest run: its altitude right after the last push before its lowest point, the *drop*
    from there to the lowest point and the least any controller could lose from that state
    (``RunRecord.least_drop_after_push``, which includes the descent speed the closed loop had
    built up before that push).
    """
    out = []
    for a in sorted({float(r["push_scale"]) for r in per_run}):
        runs = [r for r in per_run if float(r["push_scale"]) == a and int(float(r["horizon"])) == 50]
        if not runs:
            continue
        bound = push_only_bound(a)
        deep = np.array([float(r["deepest_below_start"]) for r in runs])
        worst = runs[int(np.argmin(deep))]
        pushed = [r for r in runs if np.isfinite(float(r["drop_after_push"]))]
        excess = np.array([float(r["drop_after_push"]) - float(r["least_drop_after_push"]) for r in pushed])
        out.append({
            "push_scale": a,
            "runs": len(runs),
            "push_only_bound_m": bound,
            "runs_beyond_bound": int((deep < lowest - bound).sum()),
            "median_deepest_m": float(np.median(deep)),
            "worst_deepest_m": float(worst["deepest_below_start"]),
            "worst_seed": int(float(worst["seed"])),
            "worst_at_push_m": float(worst["deepest_below_start"]) + float(worst["drop_after_push"]),
            "worst_drop_m": float(worst["drop_after_push"]),
            "worst_least_drop_m": float(worst["least_drop_after_push"]),
            "median_excess_m": float(np.median(excess)) if excess.size else float("nan"),
            "inverted_at_push": int(sum(np.cos(float(r["deepest_push_attitude"])) < 0 for r in pushed)),
        })
    return out


EXCURSION_COLUMNS = [
    ("push_scale", "push scale", "{:g}"),
    ("runs", "runs", "{:d}"),
    ("push_only_bound_m", "single-push bound [m]", "{:.3f}"),
    ("runs_beyond_bound", "runs deeper than plan's lowest point minus the bound", "{:d}"),
    ("median_deepest_m", "median deepest below start [m]", "{:.3f}"),
    ("worst_deepest_m", "worst deepest below start [m]", "{:.2f}"),
    ("worst_seed", "its seed", "{:d}"),
    ("worst_at_push_m", "its altitude after the last push before it [m]", "{:.2f}"),
    ("worst_drop_m", "its drop after that push [m]", "{:.2f}"),
    ("worst_least_drop_m", "least possible drop from there [m]", "{:.2f}"),
    ("median_excess_m", "median drop minus least drop, all runs [m]", "{:.3f}"),
    ("inverted_at_push", "runs inverted at that push", "{:d}"),
]


def write_outputs(out: Path, rows, sweep_rows, per_run, info, walls, n_main, n_sweep, n_fault, lowest: float,
                  csvs=True) -> None:
    """Every output file; ``lowest`` is :func:`plan_lowest` of the Part-2 plan; ``csvs=False``
    (``--replot``) leaves the measured CSV files and the run record alone."""
    if csvs:
        bc.write_csv(out / "robustness.csv", per_run)
        bc.write_csv(out / "robustness_summary.csv", rows + sweep_rows)
        run = {"machine": info, "walls_s": walls, "seeds": list(n_main), "sweep_seeds": n_sweep,
               "fault_seeds": n_fault}
        (out / "robustness_run.json").write_text(json.dumps(run, indent=1) + "\n")
    header = ["study"] + [label for _, label, _ in COLUMNS]
    table = [[r["study"]] + [_cell(r, k, s) for k, _, s in COLUMNS] for r in rows]
    sweep = [[r["study"]] + [_cell(r, k, s) for k, _, s in COLUMNS] for r in sweep_rows]
    by = {r["study"]: r for r in rows}
    part2_runs = [r for r in per_run if r["study"] in ("sweep", "part2")]  # every push scale and horizon
    exc = excursion_rows(part2_runs, lowest)
    bc.write_csv(out / "robustness_excursions.csv", exc)
    md = [
        "# Closed-loop robustness", "",
        f"Disturbed 10 s runs from the origin (course simulator, pushes every second). Main studies: seeds "
        f"0..{n_main[0] - 1} (Part 2) and 0..{n_main[1] - 1} (Bonus); margins and sweeps: seeds 0..{n_sweep - 1}; "
        f"QP faults: seeds 0..{n_fault - 1}. "
        "RTI MPC (library defaults: active-set QP solves, Clarabel when an active set does not settle), N = 50 "
        "unless stated. *Loop completed*: the body turns at least 2 pi - 0.3 rad and "
        "the path then comes back within 0.3 m of the start. *Settled at 10 s*: the final position is within "
        "0.3 m of the start and the final attitude within 0.3 rad of one turn (the last push comes at 9 s). "
        "*Deepest below start*: lowest p_y minus the start "
        "altitude. Step times are measured on 2 worker processes of a shared 2-core machine (inflated, noisy).", "",
        bc.markdown_table(header, table), "",
        f"Wrapped angle: largest thrust difference to the raw-angle run of the same seed, Part 2 "
        f"{by['part2']['max_du_wrapped_N']:.1e} N, Bonus {by['bonus']['max_du_wrapped_N']:.1e} N.", "",
        "QP fault studies: "
        + "; ".join(f"{k}: {int(float(by[k + ' with 10% QP failures']['injected_failures']))} of "
                    f"{int(float(by[k + ' with 10% QP failures']['qp_calls']))} QP subproblems failed"
                    for k in ("part2", "bonus"))
        + ".", "",
        "## Push scale and horizon (Part 2)", "",
        bc.markdown_table(header, sweep), "",
        "## Where the deepest points come from (Part 2, N = 50)", "",
        "*Single-push bound*: the altitude one push of the scale costs a controller that answers at once with "
        "both rotors at full thrust (dt sum_l max(0, s - l dt (2 u_max/m - g)), the Bonus back-off with the push "
        "bound s): what physics forces. A run deeper than the plan's own lowest point "
        f"({lowest:.3f} m relative to the start) minus that bound was pushed further down by the closed loop. "
        "For the deepest run: its altitude right after the last push before its lowest point, the drop "
        "from there, and the least any controller could lose from that state (upright, "
        "full thrust from the first step on; it includes the descent the closed loop had already built up). "
        "Drop minus least drop is the controller's share after that push.", "",
        bc.markdown_table([label for _, label, _ in EXCURSION_COLUMNS],
                          [[_cell(r, k, f) for k, _, f in EXCURSION_COLUMNS] for r in exc]), "",
        f"Wall time of the main studies: Part 2 {walls['part2']:.0f} s, Bonus {walls['bonus']:.0f} s "
        "(raw and wrapped runs).", "",
        "Per run: `robustness.csv`; per study: `robustness_summary.csv`; per push scale: "
        "`robustness_excursions.csv`; figures `robustness_sweep.pdf`, `robustness_excursions.pdf`, "
        "`robustness_bonus_altitude.pdf`; machine and wall times: `robustness_run.json`.", "",
        "## Machine", "", bc.machine_markdown(info), "",
    ]
    (out / "robustness.md").write_text("\n".join(md))
    write_tex_table(out, rows, sweep_rows)
    plot_sweep(out, sweep_rows)
    plot_excursions(out, part2_runs, lowest)
    plot_bonus_altitude(out, [r for r in per_run if r["study"] == "bonus"],
                        [r for r in per_run if r["study"] == "bonus nominal bound (no back-off)"])
    hardest = max(exc, key=lambda r: r["push_scale"])
    course = min(exc, key=lambda r: r["push_scale"])
    margin_seeds_low = min(float(r["min_altitude"]) for r in per_run
                           if r["study"] == "bonus" and float(r["seed"]) < n_sweep)  # the margin studies' seeds
    scale_rows = {r["push_scale"]: r for r in sweep_rows if r["horizon"] == 50}
    macros = {
        "StudyRuns": str(int(float(by["part2"]["runs"]))),
        "StudyCompletion": f"{by['part2']['completed_pct']:.1f}",
        "StudyWrappedCompletion": f"{by['part2 wrapped']['completed_pct']:.1f}",
        "StudyWrappedMaxDu": format_bound(by["part2"]["max_du_wrapped_N"], 1e-6),
        "StudyBonusWrappedMaxDu": format_bound(by["bonus"]["max_du_wrapped_N"], 1e-6),
        "StudyMarginRuns": str(int(float(by["bonus half back-off"]["runs"]))),
        "StudyBonusMarginSeedsMinAltitude": format_fixed(1e3 * margin_seeds_low, 1e-3),
        "StudyBonusRuns": str(int(float(by["bonus"]["runs"]))),
        "StudyBonusCompletion": f"{by['bonus']['completed_pct']:.1f}",
        "StudyBonusWrappedCompletion": f"{by['bonus wrapped']['completed_pct']:.1f}",
        "StudyBonusMinAltitude": format_fixed(1e3 * by["bonus"]["min_altitude_m"], 1e-3),
        "StudyBonusNominalMinAltitude": f"{by['bonus nominal bound (no back-off)']['min_altitude_m']:.3f}",
        "StudyBonusHalfBackoffMinAltitude": f"{by['bonus half back-off']['min_altitude_m']:.3f}",
        "StudyBonusMedianStepMs": f"{by['bonus']['median_solve_ms']:.2f}",
        "StudyMedianStepMs": f"{by['part2']['median_solve_ms']:.2f}",
        "StudyRecoveryRunsPct": f"{by['part2']['runs_with_recovery_pct']:.1f}",
        "StudyRecoveryMeanSteps": f"{by['part2']['mean_recovery_steps']:.1f}",
        "StudyBonusRecoveryRunsPct": f"{by['bonus']['runs_with_recovery_pct']:.1f}",
        "StudyFaultCompletion": f"{by['part2 with 10% QP failures']['completed_pct']:.1f}",
        "StudyBonusFaultCompletion": f"{by['bonus with 10% QP failures']['completed_pct']:.1f}",
        "StudyBonusFaultRuns": str(int(float(by["bonus with 10% QP failures"]["runs"]))),
        "StudyBonusFaultMinAltitude": format_fixed(1e3 * by["bonus with 10% QP failures"]["min_altitude_m"], 1e-3),
        "StudyBonusFaultUmin": f"{by['bonus with 10% QP failures']['u_min']:.2f}",
        "StudyBonusFaultUmax": f"{by['bonus with 10% QP failures']['u_max']:.2f}",
        "StudyGuaranteeRuns": str(int(float(by["bonus guarantee"]["runs"]))),
        "StudyGuaranteeCompletion": f"{by['bonus guarantee']['completed_pct']:.1f}",
        "StudyGuaranteeMinAltitude": format_fixed(1e3 * by["bonus guarantee"]["min_altitude_m"], 1e-3),
        "StudyCornerRuns": str(int(float(by["bonus corner pushes"]["runs"]))),
        "StudyCornerCompletion": f"{by['bonus corner pushes']['completed_pct']:.1f}",
        "StudyCornerMinAltitude": format_fixed(1e3 * by["bonus corner pushes"]["min_altitude_m"], 1e-3),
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
    bc.write_macros(out / "robustness_macros.tex", macros, "benchmarks/bench_robustness.py")
    print((out / "robustness.md").read_text())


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


def write_tex_table(out: Path, rows, sweep_rows) -> None:
    """``robustness.tex``: the main and variant studies, then the sweep."""
    # every run starts at p_y = 0, so the lowest altitude equals the deepest point below the start
    tex_cols = ["runs", "completed_pct", "settled_pct", "deepest_below_start_m",
                "median_solve_ms", "p99_solve_ms", "qp_failures"]
    spec = {k: s for k, _, s in COLUMNS}

    def tex_row(r):
        return [bc.tex_escape(r["study"])] + [_cell(r, k, spec[k]).replace("-", "$-$") for k in tex_cols]

    tex = bc.tex_tabular(
        "lrrrrrrr",
        [["Study", "Runs", "Loop", "Settled", "Deepest", "Median", "p99", "QP"],
         ["", "", "[\\%]", "[\\%]", "[m]", "[ms]", "[ms]", "fail."]],
        [[tex_row(r) for r in rows], [tex_row(r) for r in sweep_rows]],
        comment="Generated by benchmarks/bench_robustness.py.", tabcolsep="3pt",
    )
    (out / "robustness.tex").write_text(tex)


def replot(out: Path) -> None:
    """Rewrite the tables, figures and macros of ``out`` from its CSV files and ``robustness_run.json``."""
    import csv

    def rows(name):
        with open(out / name, newline="") as f:
            return list(csv.DictReader(f))

    def num(row):
        return {k: (float(v) if k not in ("study",) and v not in ("True", "False", "") else v) for k, v in row.items()}

    summary = [num(r) for r in rows("robustness_summary.csv")]
    sweep_rows = [r for r in summary if r.get("push_scale") not in (None, "")]
    main_rows = [r for r in summary if r.get("push_scale") in (None, "")]
    per_run = [num(r) for r in rows("robustness.csv")]
    run = json.loads((out / "robustness_run.json").read_text())
    write_outputs(out, main_rows, sweep_rows, per_run, run["machine"], run["walls_s"], tuple(run["seeds"]),
                  run["sweep_seeds"], run["fault_seeds"], plan_lowest(solve_looping().states), csvs=False)
