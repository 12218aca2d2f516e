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
2. The robust bound against the nominal one (zero push bound) and against the back-off derived
   for 0.5, 0.75 and 0.9 times the push bound, and against a constant margin :math:`b(1) = \\Delta t\\,\\bar w`
   on every knot (the ramp's first step only), Bonus, on ``--sweep-seeds`` seeds from 5000 on (seeds no other
   study flies).
3. Push scale 1.0, 1.5, 2.0, 2.5 and MPC horizon N = 10, 25, 50, 100 (Part 2), on seeds
   0..``--sweep-seeds``-1; for every run, the push before its lowest point, the altitude lost
   after it and the least any controller could lose (``robustness_excursions.*``): which part
   of the deepest points is physics and which is the controller.
4. A QP backend that fails on a random 10 % of its calls (seeded per run), Part 2 and Bonus,
   seeds 0..199 (``--fault-seeds``).
5. The Bonus altitude guarantee: seeds 0..4999 (``--guarantee-seeds``; the first ones are the
   main study's runs), and every corner of the push box at every push instant of the flight,
   one at a time on top of the random pushes of seeds 0..2 (``--corner-seeds``).
6. The push model: the Bonus controller that uses the course's push schedule (``PushModel.course()``)
   beside the default one, which does not know the instants (``PushModel.course(known_instants=False)``):
   on the main study's seeds, under the corner pushes and with QP faults; and both under pushes after
   steps 6, 12 and 18 mod 25 (``SHIFTED_PHASES``) instead of the course's 0, on the main study's seeds
   (default) and on ``--sweep-seeds`` seeds (course schedule).

Everything runs on a local process pool (2 workers) through ``concurrent.futures``; pass a
Dask client's executor to :func:`quadrotor_lib.course.robustness.run_study` for a cluster.
"""

from __future__ import annotations

import itertools
import time
from concurrent.futures import ProcessPoolExecutor
from functools import partial

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np
from bench_robustness_outputs import (
    ALTITUDE_FLOOR,
    CONSTANT_MARGIN,
    FLOOR_SCALES,
    StudyResults,
    _floor_label,
    backoff_label,
    plan_lowest,
    replot,
    shifted_label,
    write_outputs,
)

from quadrotor_lib.course.disturbance import PushModel
from quadrotor_lib.course.looping import solve_looping
from quadrotor_lib.course.mpc import MPCController
from quadrotor_lib.course.robustness import RunSpec, run_one, run_study, summarize
from quadrotor_lib.engine.parallel import map_chunks

PUSH_SCALES = (1.0, 1.5, 2.0, 2.5)
BACKOFF_SCALES = (0.5, 0.75, 0.9, 1.0)  # the back-off derived for these shares of the push bound
MARGIN_FIRST_SEED = 5000  # the margin studies' seeds: after those of the guarantee study
HORIZONS = (10, 25, 50, 100)
SHIFTED_PHASES = (6, 12, 18)  # pushes after these steps mod 25 instead of the course's 0
PUSH_MODELS = {"unknown instants": PushModel.course(known_instants=False), "course schedule": PushModel.course()}
FAULT_RATE = 0.1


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


def _constant_margin(plan, seeds: tuple[int, ...]):
    """The default Bonus controller with its back-off ramp replaced by the constant :math:`b(1) = \\Delta t\\,\\bar w`
    on every knot (the recovery fallback unchanged): whether the rest of the ramp is needed."""
    ctrl = MPCController(plan, min_altitude=0.0)
    ctrl.backoff = np.where(np.arange(len(ctrl.backoff)) > 0, ctrl.backoff[1], 0.0)
    return [run_one(ctrl, RunSpec(s))[0] for s in seeds]


# ----------------------------------------------------------------------------- summaries


# the summary row of a study: row key -> (summarize key, scale)
_ROW_FIELDS = {
    "runs": ("runs", 1), "completed_pct": ("completion_rate", 100),
    "final_within_tol_pct": ("final_within_closure_tol", 100),
    "settled_pct": ("settled_rate", 100), "deepest_below_start_m": ("deepest_below_start", 1),
    "min_altitude_m": ("min_altitude", 1), "max_final_error_m": ("max_final_position_error", 1),
    "mean_rms_tracking_m": ("mean_rms_tracking_error", 1), "max_tracking_m": ("max_tracking_error", 1),
    "median_solve_ms": ("median_solve_time", 1e3), "p99_solve_ms": ("p99_solve_time", 1e3),
    "max_solve_ms": ("max_solve_time", 1e3), "qp_failures": ("qp_failures", 1),
    "backend_steps_per_mille": ("backend_step_share", 1e3), "saturated_steps_per_mille": ("saturated_step_share", 1e3),
    "lowest_after_push_m": ("lowest_after_push", 1), "max_bound_multiplier": ("max_bound_multiplier", 1),
    "mean_recovery_steps": ("mean_recovery_steps", 1), "u_min": ("u_min", 1), "u_max": ("u_max", 1),
    "all_finite": ("all_finite", 1),
}


def _row(label: str, records, extra: dict | None = None) -> dict:
    s = summarize(records)
    row = {"study": label}
    row.update({key: s[name] if scale == 1 else scale * s[name] for key, (name, scale) in _ROW_FIELDS.items()})
    row["runs_with_recovery_pct"] = 100 * s["runs_with_recovery"] / s["runs"]
    row.update(extra or {})
    return row


class _Collect:
    """The summary rows and the per-run rows of the studies, in the order they run."""

    def __init__(self) -> None:
        self.rows, self.per_run = [], []

    def add(self, label: str, records, extra: dict | None = None, study: str | None = None,
            summary: bool = True) -> None:
        if summary:
            self.rows.append(_row(label, records, extra))
        self.per_run += [{"study": study or label, **r.flat()} for r in records]


def _seed_counts(args) -> dict:
    """The seed counts of the studies from the command line (quick: a smoke run)."""
    n_main = args.seeds or (2 if args.quick else 1000)
    n_bonus = args.bonus_seeds or n_main
    return {"main": n_main, "bonus": n_bonus, "sweep": args.sweep_seeds or (1 if args.quick else 150),
            "fault": args.fault_seeds or (1 if args.quick else 200),
            "guarantee": max(args.guarantee_seeds or (3 if args.quick else 5000), n_bonus),
            "corner": args.corner_seeds or (1 if args.quick else 3)}


def _main_studies(pool, arrays, kwargs, n: dict, out: _Collect) -> tuple[dict, dict]:
    """Part 2 and Bonus, raw and wrapped angle: the records of the raw runs and the wall times."""
    main_records, walls = {}, {}
    for key, n_seeds in (("part2", n["main"]), ("bonus", n["bonus"])):
        t0 = time.perf_counter()
        print(f"{key}: raw and wrapped angle, {n_seeds} seeds ...", flush=True)
        res = map_chunks(partial(_raw_and_wrapped, arrays[key], kwargs[key]), range(n_seeds), executor=pool)
        walls[key] = time.perf_counter() - t0
        raw, wrapped, du = [r for r, _, _ in res], [w for _, w, _ in res], max(d for _, _, d in res)
        main_records[key] = raw
        out.add(key, raw, {"max_du_wrapped_N": du})
        out.add(f"{key} wrapped", wrapped, {"max_du_wrapped_N": du})
    return main_records, walls


def _corner_specs(seeds: int) -> list[RunSpec]:
    """Every corner of the push box at every course push of the flight, one at a time, on the pushes of ``seeds``."""
    pushes_per_run = len(PushModel.course().push_steps(250))
    return [RunSpec(s, forced_push=(k, c)) for s in range(seeds) for k in range(pushes_per_run)
            for c in itertools.product((-1.0, 1.0), repeat=3)]


def _guarantee(pool, bonus, n: dict, main: list, out: _Collect, label: str, **kwargs) -> None:
    """A guarantee row: the main study's records ``main`` and the seeds after them up to ``n["guarantee"]``, flown
    with the controller options ``kwargs``; only the new runs are added to the per-run records."""
    more = run_study(bonus, [RunSpec(s) for s in range(n["bonus"], n["guarantee"])], executor=pool,
                     **kwargs) if n["guarantee"] > n["bonus"] else []
    out.rows.append(_row(label, main + more))
    out.add(label, more, summary=False)


def _bonus_studies(pool, bonus, n: dict, main_bonus: list, out: _Collect) -> None:
    """The Bonus altitude guarantee (more seeds, corner pushes) and its margins."""
    print(f"bonus altitude guarantee: {n['guarantee']} seeds, corner pushes on {n['corner']} ...", flush=True)
    _guarantee(pool, bonus, n, main_bonus, out, "bonus guarantee", min_altitude=0.0)
    corners = _corner_specs(n["corner"])
    out.add("bonus corner pushes", run_study(bonus, corners, executor=pool, min_altitude=0.0))
    print(f"bonus margins, {n['sweep']} seeds ...", flush=True)
    margin_specs = [RunSpec(s) for s in range(MARGIN_FIRST_SEED, MARGIN_FIRST_SEED + n["sweep"])]
    margins = [("bonus nominal bound (no back-off)", PushModel(bound=(0, 0, 0)))]
    margins += [(backoff_label(a), PushModel.course(known_instants=False).scaled(a)) for a in BACKOFF_SCALES]
    for label, pushes in margins:
        out.add(label, run_study(bonus, margin_specs, executor=pool, min_altitude=0.0, pushes=pushes))
    out.add(CONSTANT_MARGIN, map_chunks(partial(_constant_margin, bonus), [s.seed for s in margin_specs],
                                        executor=pool))


def _push_model_studies(pool, bonus, n: dict, out: _Collect) -> None:
    """The Bonus with the course-schedule push model on the default's studies, and both models under pushes
    at shifted instants."""
    print(f"bonus push models: {n['bonus']} seeds, corners, faults, phases {SHIFTED_PHASES} ...", flush=True)
    schedule = {"min_altitude": 0.0, "pushes": PUSH_MODELS["course schedule"]}
    corners = _corner_specs(n["corner"])
    main = run_study(bonus, [RunSpec(s) for s in range(n["bonus"])], executor=pool, **schedule)
    out.add("bonus, course-schedule model", main)
    _guarantee(pool, bonus, n, main, out, "bonus guarantee, course-schedule model", **schedule)
    out.add("bonus corner pushes, course-schedule model", run_study(bonus, corners, executor=pool, **schedule))
    out.add(f"bonus with {FAULT_RATE:.0%} QP failures, course-schedule model",
            run_study(bonus, [RunSpec(s, qp_failure_rate=FAULT_RATE) for s in range(n["fault"])], executor=pool,
                      **schedule), study="bonus faults, course-schedule model")
    for phase in SHIFTED_PHASES:  # the default on the main study's seed count, the other on the sweeps'
        for model, pushes in PUSH_MODELS.items():
            seeds = n["bonus"] if model == "unknown instants" else n["sweep"]
            specs = [RunSpec(s, push_phase=phase) for s in range(seeds)]
            out.add(shifted_label(phase, model), run_study(bonus, specs, executor=pool, min_altitude=0.0,
                                                           pushes=pushes))


def _part2_sweeps(pool, part2, n_sweep: int, main_part2: list, out: _Collect) -> list:
    """Part 2 under harder pushes, other horizons, without the angle lift and with an altitude floor; the sweep
    rows (push scale, horizon)."""
    print(f"push scales and horizons, {n_sweep} seeds ...", flush=True)
    base = {(1.0, 50): [r for r in main_part2 if r.seed < n_sweep]}
    specs = [RunSpec(s, push_scale=a) for a in PUSH_SCALES[1:] for s in range(n_sweep)]
    specs += [RunSpec(s, horizon=h) for h in HORIZONS if h != 50 for s in range(n_sweep)]
    recs = run_study(part2, specs, executor=pool)
    for r in recs:
        base.setdefault((r.push_scale, r.horizon), []).append(r)
    sweep_rows = [_row(f"part2 push x{a:g}, N={h}", group, {"push_scale": a, "horizon": h})
                  for (a, h), group in sorted(base.items())]
    out.add("sweep", recs, summary=False)
    for a in PUSH_SCALES[2:]:  # the same hard pushes without lifting the measured angle: what the lifting buys
        unlifted = run_study(part2, [RunSpec(s, push_scale=a) for s in range(n_sweep)], executor=pool,
                             lift_angle=False)
        out.add(f"part2 push x{a:g}, angle not lifted", unlifted, study=f"push x{a:g} unlifted")
    print(f"altitude floor {ALTITUDE_FLOOR:g} m, {n_sweep} seeds ...", flush=True)
    for a in FLOOR_SCALES:
        out.add(_floor_label(a), run_study(part2, [RunSpec(s, push_scale=a) for s in range(n_sweep)],
                                           executor=pool, min_altitude=ALTITUDE_FLOOR))
    return sweep_rows


def _fault_studies(pool, arrays, kwargs, n_fault: int, out: _Collect) -> None:
    """Part 2 and Bonus with a share ``FAULT_RATE`` of the QP solves failing."""
    print(f"random QP failures ({FAULT_RATE:.0%}), {n_fault} seeds ...", flush=True)
    for key in ("part2", "bonus"):
        recs = run_study(arrays[key], [RunSpec(s, qp_failure_rate=FAULT_RATE) for s in range(n_fault)],
                         executor=pool, **kwargs[key])
        counts = {"injected_failures": sum(r.faults["injected"] for r in recs),
                  "qp_calls": sum(r.faults["calls"] for r in recs)}
        out.add(f"{key} with {FAULT_RATE:.0%} QP failures", recs, counts, study=f"{key} faults")


def main(argv=None) -> dict:
    def seeds(help_text: str) -> dict:
        return {"type": int, "default": None, "help": help_text}

    args, out_dir = bc.command_line(
        __doc__, argv, "bench_robustness", "smoke run: a few seeds, output to a temporary folder",
        ("--seeds", seeds("seeds of the main studies (default 1000, quick 2)")),
        ("--bonus-seeds", seeds("seeds of the Bonus main study (default: --seeds)")),
        ("--sweep-seeds", seeds("seeds per sweep point (default 150, quick 1)")),
        ("--fault-seeds", seeds("seeds of the fault study (default 200, quick 1)")),
        ("--guarantee-seeds", seeds("seeds of the Bonus altitude study (default 5000, quick 3)")),
        ("--corner-seeds", seeds("background seeds of the corner-push runs (default 3, quick 1)")),
        ("--processes", {"type": int, "default": 2}),
        ("--replot", {"action": "store_true",
                      "help": "only rewrite tables, figures and macros from the CSV files of --output-dir"}))
    if args.replot:
        replot(out_dir)
        return {"output_dir": out_dir}
    n, info = _seed_counts(args), bc.machine_info()
    plans = {"part2": solve_looping(), "bonus": solve_looping(min_altitude=0.0)}
    arrays = {k: (p.states, p.controls) for k, p in plans.items()}
    kwargs = {"part2": {}, "bonus": {"min_altitude": 0.0}}
    out = _Collect()
    with ProcessPoolExecutor(max_workers=args.processes) as pool:
        main_records, walls = _main_studies(pool, arrays, kwargs, n, out)
        _bonus_studies(pool, arrays["bonus"], n, main_records["bonus"], out)
        _push_model_studies(pool, arrays["bonus"], n, out)
        sweep_rows = _part2_sweeps(pool, arrays["part2"], n["sweep"], main_records["part2"], out)
        _fault_studies(pool, arrays, kwargs, n["fault"], out)
    write_outputs(out_dir, StudyResults(out.rows, sweep_rows, out.per_run, info, walls, (n["main"], n["bonus"]),
                                        n["sweep"], n["fault"], plan_lowest(plans["part2"].states)))
    return {"rows": out.rows, "sweep": sweep_rows, "output_dir": out_dir}


if __name__ == "__main__":
    main()
