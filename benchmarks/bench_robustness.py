#!/usr/bin/env python
"""Closed-loop robustness of the MPC: many seeds, wrapped angles, harder pushes, horizons, QP faults.

Run from the repository root::

    python benchmarks/bench_robustness.py            # full run -> benchmarks/results/robustness*
    python benchmarks/bench_robustness.py --quick    # smoke run (a few seeds) -> a temporary folder

1. Seeds 0..999 (``--seeds``), course pushes, from the origin, Part 2 (plan: ``solve_looping()``)
   and Bonus (plan: ``solve_looping(min_altitude=0.0)``, ``MPCController(min_altitude=0.0)``,
   the robust bound). Every seed is flown twice in the same task, with the raw angle and with
   :math:`\\theta` wrapped to :math:`[-\\pi, \\pi)` before it reaches the controller; the largest
   thrust difference between the two is recorded.
2. The robust bound against the nominal one (zero push bound) and against the back-off
   derived for half the push bound, Bonus, on the first ``--sweep-seeds`` seeds.
3. Push scale 1.0, 1.5, 2.0, 2.5 and MPC horizon N = 10, 25, 50, 100 (Part 2), on seeds
   0..``--sweep-seeds``-1; for every run, the push before its lowest point, the altitude lost
   after it and the least any controller could lose (``robustness_excursions.*``): which part
   of the deepest points is physics and which is the controller.
4. A QP backend that fails on a random 10 % of its calls (seeded per run), Part 2 and Bonus,
   seeds 0..199 (``--fault-seeds``).
5. The Bonus altitude guarantee: seeds 0..4999 (``--guarantee-seeds``; the first ones are the
   main study's runs), and every corner of the push box at every push instant of the flight,
   one at a time on top of the random pushes of seeds 0..2 (``--corner-seeds``).

Everything runs on a local process pool (2 workers) through ``concurrent.futures``; pass a
Dask client's executor to :func:`quadrotor_lib.robustness.run_study` for a cluster.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np

from quadrotor_lib.disturbance import PushModel
from quadrotor_lib.looping import solve_looping
from quadrotor_lib.mpc import MPCController
from quadrotor_lib.robustness import RunSpec, map_chunks, run_one, run_study, summarize
from quadrotor_lib.solver.faults import random_qp_failures
from quadrotor_lib.tightening import altitude_backoff
from quadrotor_lib.viz import format_bound, format_fixed

PUSH_SCALES = (1.0, 1.5, 2.0, 2.5)
HORIZONS = (10, 25, 50, 100)
FAULT_RATE = 0.1
# An altitude floor for the Part-2 MPC (the Bonus's tightened soft bound, ``min_altitude``) below
# the plan's own dip: what it does to the excursions the controller could avoid.
ALTITUDE_FLOOR = -0.1
FLOOR_SCALES = (1.0, 2.5)


# ----------------------------------------------------------------------------- tasks (run in workers)
def _raw_and_wrapped(plan, kwargs: dict, seeds: tuple[int, ...]):
    """Fly each seed with the raw and the wrapped angle; records and the largest thrust difference."""
    ctrl = MPCController(plan, **kwargs)
    out = []
    for s in seeds:
        raw, f_raw = run_one(ctrl, RunSpec(s))
        wrapped, f_wrap = run_one(ctrl, RunSpec(s, wrapped=True))
        out.append((raw, wrapped, float(np.abs(f_raw.controls - f_wrap.controls).max())))
    return out


def _with_faults(plan, kwargs: dict, seeds: tuple[int, ...]):
    ctrl = MPCController(plan, **kwargs)
    out = []
    for s in seeds:
        with random_qp_failures(FAULT_RATE, seed=10_000 + s) as faults:
            record, _ = run_one(ctrl, RunSpec(s))
        out.append((record, faults.injected, faults.calls))
    return out


# ----------------------------------------------------------------------------- summaries
def _floor_label(scale: float) -> str:
    return f"part2 push x{scale:g}, altitude floor {ALTITUDE_FLOOR:g} m"


def _row(label: str, records, extra: dict | None = None) -> dict:
    s = summarize(records)
    row = {
        "study": label,
        "runs": s["runs"],
        "completed_pct": 100 * s["completion_rate"],
        "final_within_tol_pct": 100 * s["final_within_closure_tol"],
        "settled_pct": 100 * s["settled_rate"],
        "deepest_below_start_m": s["deepest_below_start"],
        "min_altitude_m": s["min_altitude"],
        "max_final_error_m": s["max_final_position_error"],
        "mean_rms_tracking_m": s["mean_rms_tracking_error"],
        "max_tracking_m": s["max_tracking_error"],
        "median_solve_ms": 1e3 * s["median_solve_time"],
        "p99_solve_ms": 1e3 * s["p99_solve_time"],
        "max_solve_ms": 1e3 * s["max_solve_time"],
        "qp_failures": s["qp_failures"],
        "runs_with_recovery_pct": 100 * s["runs_with_recovery"] / s["runs"],
        "mean_recovery_steps": s["mean_recovery_steps"],
        "u_min": s["u_min"],
        "u_max": s["u_max"],
        "all_finite": s["all_finite"],
    }
    row.update(extra or {})
    return row


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke run: a few seeds, output to a temporary folder")
    ap.add_argument("--seeds", type=int, default=None, help="seeds of the main studies (default 1000, quick 2)")
    ap.add_argument("--bonus-seeds", type=int, default=None, help="seeds of the Bonus main study (default: --seeds)")
    ap.add_argument("--sweep-seeds", type=int, default=None, help="seeds per sweep point (default 150, quick 1)")
    ap.add_argument("--fault-seeds", type=int, default=None, help="seeds of the fault study (default 200, quick 1)")
    ap.add_argument("--guarantee-seeds", type=int, default=None,
                    help="seeds of the Bonus altitude study (default 5000, quick 3)")
    ap.add_argument("--corner-seeds", type=int, default=None,
                    help="background seeds of the corner-push runs (default 3, quick 1)")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--replot", action="store_true",
                    help="only rewrite tables, figures and macros from the CSV files of --output-dir")
    ap.add_argument("--output-dir", default=None)
    args = ap.parse_args(argv)
    n_main = args.seeds or (2 if args.quick else 1000)
    n_bonus = args.bonus_seeds or n_main
    n_sweep = args.sweep_seeds or (1 if args.quick else 150)
    n_fault = args.fault_seeds or (1 if args.quick else 200)
    n_guarantee = max(args.guarantee_seeds or (3 if args.quick else 5000), n_bonus)
    n_corner = args.corner_seeds or (1 if args.quick else 3)
    out = bc.output_directory(args.quick, args.output_dir, "bench_robustness_")
    if args.replot:
        replot(out)
        return {"output_dir": out}
    info = bc.machine_info()
    plans = {"part2": solve_looping(), "bonus": solve_looping(min_altitude=0.0)}
    arrays = {k: (p.states, p.controls) for k, p in plans.items()}
    kwargs = {"part2": {}, "bonus": {"min_altitude": 0.0}}
    rows, per_run, walls = [], [], {}
    with ProcessPoolExecutor(max_workers=args.processes) as pool:
        main_records = {}
        for key, n_seeds in (("part2", n_main), ("bonus", n_bonus)):
            t0 = time.perf_counter()
            print(f"{key}: raw and wrapped angle, {n_seeds} seeds ...", flush=True)
            res = map_chunks(_raw_and_wrapped, arrays[key], kwargs[key], range(n_seeds), executor=pool)
            walls[key] = time.perf_counter() - t0
            raw = [r for r, _, _ in res]
            wrapped = [w for _, w, _ in res]
            du = max(d for _, _, d in res)
            main_records[key] = raw
            rows.append(_row(f"{key}", raw, {"max_du_wrapped_N": du}))
            rows.append(_row(f"{key} wrapped", wrapped, {"max_du_wrapped_N": du}))
            per_run += [{"study": key, **asdict(r)} for r in raw] + [{"study": f"{key} wrapped", **asdict(r)}
                                                                      for r in wrapped]
        print(f"bonus altitude guarantee: {n_guarantee} seeds, corner pushes on {n_corner} ...", flush=True)
        more = run_study(arrays["bonus"], [RunSpec(s) for s in range(n_bonus, n_guarantee)], executor=pool,
                         **kwargs["bonus"]) if n_guarantee > n_bonus else []
        rows.append(_row("bonus guarantee", main_records["bonus"] + more))
        per_run += [{"study": "bonus guarantee", **asdict(r)} for r in more]
        pushes_per_run = len(PushModel.course().push_steps(250))
        corners = [RunSpec(s, forced_push=(n, c)) for s in range(n_corner) for n in range(pushes_per_run)
                   for c in itertools.product((-1.0, 1.0), repeat=3)]
        recs = run_study(arrays["bonus"], corners, executor=pool, **kwargs["bonus"])
        rows.append(_row("bonus corner pushes", recs))
        per_run += [{"study": "bonus corner pushes", **asdict(r)} for r in recs]
        print(f"bonus margins, {n_sweep} seeds ...", flush=True)
        margin_specs = [RunSpec(s) for s in range(n_sweep)]
        half = PushModel.course().scaled(0.5)
        for label, extra in (("bonus nominal bound (no back-off)", {"pushes": PushModel(bound=(0, 0, 0))}),
                             ("bonus half back-off", {"pushes": half})):
            recs = run_study(arrays["bonus"], margin_specs, executor=pool, min_altitude=0.0, **extra)
            rows.append(_row(label, recs))
            per_run += [{"study": label, **asdict(r)} for r in recs]
        print(f"push scales and horizons, {n_sweep} seeds ...", flush=True)
        sweep_rows = []
        base = {(1.0, 50): [r for r in main_records["part2"] if r.seed < n_sweep]}
        specs = [RunSpec(s, push_scale=a) for a in PUSH_SCALES[1:] for s in range(n_sweep)]
        specs += [RunSpec(s, horizon=n) for n in HORIZONS if n != 50 for s in range(n_sweep)]
        recs = run_study(arrays["part2"], specs, executor=pool)
        for r in recs:
            base.setdefault((r.push_scale, r.horizon), []).append(r)
        for (a, n), group in sorted(base.items()):
            sweep_rows.append(_row(f"part2 push x{a:g}, N={n}", group, {"push_scale": a, "horizon": n}))
        per_run += [{"study": "sweep", **asdict(r)} for r in recs]
        # the same hard pushes without lifting the measured angle: what the lifting buys
        for a in PUSH_SCALES[2:]:
            unlifted = run_study(arrays["part2"], [RunSpec(s, push_scale=a) for s in range(n_sweep)], executor=pool,
                                 lift_angle=False)
            rows.append(_row(f"part2 push x{a:g}, angle not lifted", unlifted))
            per_run += [{"study": f"push x{a:g} unlifted", **asdict(r)} for r in unlifted]
        print(f"altitude floor {ALTITUDE_FLOOR:g} m, {n_sweep} seeds ...", flush=True)
        for a in FLOOR_SCALES:
            floor = run_study(arrays["part2"], [RunSpec(s, push_scale=a) for s in range(n_sweep)], executor=pool,
                              min_altitude=ALTITUDE_FLOOR)
            rows.append(_row(_floor_label(a), floor))
            per_run += [{"study": _floor_label(a), **asdict(r)} for r in floor]
        print(f"random QP failures ({FAULT_RATE:.0%}), {n_fault} seeds ...", flush=True)
        for key in ("part2", "bonus"):
            res = map_chunks(_with_faults, arrays[key], kwargs[key], range(n_fault), executor=pool)
            recs = [r for r, _, _ in res]
            injected = sum(i for _, i, _ in res)
            calls = sum(c for _, _, c in res)
            rows.append(_row(f"{key} with {FAULT_RATE:.0%} QP failures", recs,
                             {"injected_failures": injected, "qp_calls": calls}))
            per_run += [{"study": f"{key} faults", **asdict(r)} for r in recs]

    write_outputs(out, rows, sweep_rows, per_run, info, walls, (n_main, n_bonus), n_sweep, n_fault,
                  plan_lowest(plans["part2"].states))
    return {"rows": rows, "sweep": sweep_rows, "output_dir": out}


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


def push_only_bound(scale: float) -> float:
    """Least altitude a single push of scale ``scale`` costs the plan's state: the Bonus back-off
    sum with the push bound :math:`s\\bar w` and full upward thrust :math:`2u_{\\max}/m - g`, at hover."""
    return float(altitude_backoff(PushModel.course().scaled(scale), steps=250)[-1])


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


def plot_excursions(out: Path, runs: list[dict], lowest: float) -> None:
    """Deepest point of every run against push scale, with the single-push bound; drop after the
    last push against the least possible drop from the same state."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in runs if int(float(r["horizon"])) == 50]
    scales = sorted({float(r["push_scale"]) for r in runs})
    rng = np.random.default_rng(0)  # horizontal jitter of the strip plot only
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(6.3, 2.6), constrained_layout=True)
    for i, a in enumerate(scales):
        group = [r for r in runs if float(r["push_scale"]) == a]
        ax1.scatter(a + 0.06 * rng.standard_normal(len(group)), [float(r["deepest_below_start"]) for r in group],
                    s=4, color=f"C{i}", alpha=0.5)
        pushed = [r for r in group if np.isfinite(float(r["drop_after_push"]))]
        ax2.scatter([float(r["least_drop_after_push"]) for r in pushed], [float(r["drop_after_push"]) for r in pushed],
                    s=6, color=f"C{i}", alpha=0.6, label=f"$s = {a:g}$")
    fine = np.linspace(min(scales), max(scales), 50)
    ax1.plot(fine, [lowest - push_only_bound(a) for a in fine], "k-", linewidth=1.0,
             label="plan's lowest point $-$ single-push bound")
    ax1.set_yscale("symlog", linthresh=0.5)  # linear above -0.5 m, logarithmic below
    ticks = [0.0, -0.25, -0.5, -1.0, -2.0, -4.0, -8.0]
    ax1.set_yticks(ticks, [f"{t:g}".replace("-", "\u2212") for t in ticks])
    ax1.set(xlabel="push scale $s$", ylabel="deepest below start [m]")
    ax1.legend(fontsize=7, loc="lower left")
    top = max(float(r["least_drop_after_push"]) for r in runs if np.isfinite(float(r["least_drop_after_push"])))
    ax2.plot([0, top], [0, top], "k-", linewidth=0.8, label="drop = least possible drop")
    ax2.set(xlabel="least possible drop after the last push [m]", ylabel="drop to the lowest point [m]")
    ax2.legend(fontsize=7, loc="upper right")
    for ax in (ax1, ax2):
        ax.tick_params(labelsize=8)
        ax.xaxis.label.set_size(8)
        ax.yaxis.label.set_size(8)
    fig.savefig(out / "robustness_excursions.pdf", metadata={"CreationDate": None})
    fig.savefig(out / "robustness_excursions.png", dpi=150, metadata={"Software": None})
    plt.close(fig)


def plot_bonus_altitude(out: Path, robust: list[dict], nominal: list[dict]) -> None:
    """Histogram of the lowest altitude of every Bonus run, robust bound against the nominal one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lows = 1e3 * np.array([r["min_altitude"] for r in robust])
    nominal_lows = 1e3 * np.array([r["min_altitude"] for r in nominal])
    fig, ax = plt.subplots(figsize=(6.3, 2.4), constrained_layout=True)
    edges = np.linspace(min(lows.min(), nominal_lows.min(initial=0.0)) - 1.0, max(lows.max(), 1.0) + 1.0, 41)
    ax.hist(nominal_lows, bins=edges, color="C3", alpha=0.6, label=f"nominal bound ({len(nominal_lows)} runs)")
    ax.hist(lows, bins=edges, color="C0", alpha=0.8, label=f"robust bound ({len(lows)} runs)")
    ax.axvline(0.0, color="k", linewidth=0.8, label="$p_y = 0$")
    ax.set_yscale("log")  # the two studies have different sizes
    ax.set(xlabel="lowest altitude of the run, $\\min_i p_{y,i}$ [mm]", ylabel="runs (log scale)")
    ax.legend(fontsize=8)
    ax.tick_params(labelsize=8)
    ax.xaxis.label.set_size(8)
    ax.yaxis.label.set_size(8)
    fig.savefig(out / "robustness_bonus_altitude.pdf", metadata={"CreationDate": None})
    fig.savefig(out / "robustness_bonus_altitude.png", dpi=150, metadata={"Software": None})
    plt.close(fig)


def plot_sweep(out: Path, sweep_rows) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scale_rows = sorted((r for r in sweep_rows if r["horizon"] == 50), key=lambda r: r["push_scale"])
    horizon_rows = sorted((r for r in sweep_rows if r["push_scale"] == 1.0), key=lambda r: r["horizon"])
    fig, axes = plt.subplots(1, 3, figsize=(6.3, 2.5), constrained_layout=True)
    s = [r["push_scale"] for r in scale_rows]
    axes[0].plot(s, [r["completed_pct"] for r in scale_rows], "o-", label="loop completed")
    axes[0].plot(s, [r["settled_pct"] for r in scale_rows], "s--", label="settled at 10 s")
    axes[0].set(xlabel="push scale $s$", ylabel="runs [%]", ylim=(0, 105))
    axes[0].legend(fontsize=8, loc="lower left")
    axes[1].plot(s, [r["deepest_below_start_m"] for r in scale_rows], "o-")
    axes[1].set(xlabel="push scale $s$", ylabel="deepest below start [m]")
    n = [r["horizon"] for r in horizon_rows]
    rms_mm = [1e3 * r["mean_rms_tracking_m"] for r in horizon_rows]
    axes[2].plot(n, rms_mm, "o-", label="mean RMS error [mm]")
    axes[2].set_ylim(0.0, 1.3 * max(rms_mm))  # from zero: the differences between horizons are sub-millimetre
    ax2 = axes[2].twinx()
    ax2.plot(n, [r["median_solve_ms"] for r in horizon_rows], "s--", color="C1", label="median step [ms]")
    axes[2].set(xlabel="horizon $N$", ylabel="mean RMS tracking error [mm]")
    ax2.set_ylabel("median step [ms]")
    handles = axes[2].get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    axes[2].legend(handles, [h.get_label() for h in handles], fontsize=6, loc="lower center", bbox_to_anchor=(0.5, 1.0),
                   frameon=False)
    for ax in (*axes, ax2):
        ax.tick_params(labelsize=8)
        ax.xaxis.label.set_size(8)
        ax.yaxis.label.set_size(8)
    fig.savefig(out / "robustness_sweep.pdf", metadata={"CreationDate": None})
    fig.savefig(out / "robustness_sweep.png", dpi=150, metadata={"Software": None})
    plt.close(fig)


if __name__ == "__main__":
    main()
