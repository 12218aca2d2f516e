"""The robust Bonus under pushes at instants the controller does not know: every phase of the push period.

``python benchmarks/bench_push_phases.py [--quick] [--seeds N] [--output-dir DIR]`` -> ``push_phases.md``,
``push_phases.csv``, ``push_phases_macros.tex`` (``--macros``: only the macros, from the CSV of ``--output-dir``).

The course pushes come after steps 0, 25, 50, ...; here they come after steps p, p + 25, ... for every phase
p = 0..24 (same push bound, one per second), flown by the Bonus MPC (`min_altitude=0.0`) with the course-schedule
model (`PushModel.course()`: it tightens the knots the schedule's next push can hit) and with the unknown-instant
model (the default, `PushModel.course(known_instants=False)`: the ramp from the first knot at every step).
Per phase: ``seeds`` random-push runs with each model, and with the unknown-instant model every corner of the
push box on (v_x, v_y, omega) at every push of the run (on the pushes of seed 0), also with the recovery
mode's Part-2 attitude factor instead of the Bonus one (`RecoveryMode.attitude_scale` for
`bounded_attitude_scale`). Then the price of not knowing the instants where they are the course's (phase 0): the
mean RMS tracking error of both models over ``cost_seeds`` seeds.
"""

from __future__ import annotations

import csv
import itertools
import time
from concurrent.futures import ProcessPoolExecutor
from functools import partial

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np

from quadrotor_lib.course.disturbance import ForcedPushRng, PushModel
from quadrotor_lib.course.looping import solve_looping
from quadrotor_lib.course.metrics import loop_metrics
from quadrotor_lib.course.mpc import MPCController, RecoveryMode
from quadrotor_lib.course.simulator import fly
from quadrotor_lib.engine.parallel import map_chunks
from quadrotor_lib.viz import format_fixed

MODELS = {"course schedule": PushModel.course(), "unknown instants": PushModel.course(known_instants=False)}
# the default once more, its recovery mode with the Part-2 attitude factor instead of the Bonus one (the corners)
PART2_FACTOR = "unknown instants, Part-2 recovery factor"
CONTROLLERS = {**{m: {"pushes": pushes} for m, pushes in MODELS.items()},
               PART2_FACTOR: {"pushes": MODELS["unknown instants"],
                              "recovery_mode": RecoveryMode(bounded_attitude_scale=RecoveryMode().attitude_scale)}}
CORNERS = tuple(itertools.product((-1.0, 1.0), repeat=3))
BELOW = 1e-6  # m: a run lower than -BELOW is below the ground (the QP tolerance and rounding above it)
TABLE = bc.Table([
    bc.Column("model", "model", text=str), bc.Column("phase", "phase", text=str), bc.Column("runs", "runs", text=str),
    bc.Column("corner runs", "corner_runs", text=str),
    bc.Column("min altitude [mm]", "min_mm", text=lambda v: f"{v:.4f}"),
    bc.Column("runs below -1e-6 m", "below", text=str), bc.Column("loop completed [%]", "completed_pct"),
    bc.Column("mean RMS tracking error [m]", "mean_rms", text=lambda v: f"{v:.4f}"),
])


def _fly(plan, task) -> dict:
    """One run: ``task`` is (model name, phase, seed or None, (push index, corner) or None)."""
    model, phase, seed, corner = task
    mpc = MPCController(plan, min_altitude=0.0, **CONTROLLERS[model])
    rng = None if corner is None else ForcedPushRng(0, *corner)  # the pushes of seed 0, one at a corner
    flight = fly(np.zeros(6), mpc, 250, pushes=PushModel(first_step=phase), seed=0 if seed is None else seed, rng=rng)
    m = loop_metrics(flight.states, mpc.reference_states[:251])
    return dict(model=model, phase=phase, seed=-1 if seed is None else seed, corner=corner is not None,  # -1: corner
                min_altitude=float(flight.states[:, 2].min()), completed=bool(m.completed),
                rms=float(m.rms_tracking_error))


def _chunk(plan, tasks) -> list[dict]:
    return [_fly(plan, t) for t in tasks]


def _tasks(seeds: int, phases, cost_seeds: int) -> list[tuple]:
    tasks = [(model, p, s, None) for p in phases for model in MODELS for s in range(seeds)]
    for p in phases:
        pushes = len(PushModel(first_step=p).push_steps(250))
        tasks += [(m, p, None, (n, c)) for m in ("unknown instants", PART2_FACTOR) for n in range(pushes)
                  for c in CORNERS]
    tasks += [(model, 0, s, None) for model in MODELS for s in range(seeds, seeds + cost_seeds)]
    return tasks


def _summary(runs: list[dict], phases) -> list[dict]:
    rows = []
    for model, p in itertools.product(CONTROLLERS, phases):
        group = [r for r in runs if r["model"] == model and r["phase"] == p]
        if not group:
            continue
        random = [r for r in group if not r["corner"]]
        low = min(r["min_altitude"] for r in group)
        rows.append(dict(model=model, phase=p, runs=len(random), corner_runs=len(group) - len(random),
                         min_mm=1e3 * low, below=sum(r["min_altitude"] < -BELOW for r in group),
                         completed_pct=100 * float(np.mean([r["completed"] for r in group])),
                         mean_rms=float(np.mean([r["rms"] for r in random])) if random else float("nan")))
    return rows


def phase_macros(runs: list[dict]) -> dict[str, str]:
    """The report's macros: per model the phases where a run went below the ground, the lowest run, and the worst
    unknown-instant run (phase, lowest altitude); the run counts."""
    macros = {}
    words = (("course schedule", "Schedule"), ("unknown instants", "Unknown"), (PART2_FACTOR, "PartTwoFactor"))
    for model, word in words:
        group = [r for r in runs if r["model"] == model]
        low = sorted({int(r["phase"]) for r in group if float(r["min_altitude"]) < -BELOW})
        worst = min(group, key=lambda r: float(r["min_altitude"]))
        phases = sorted({int(r["phase"]) for r in group})
        macros |= {f"Phases{word}Failing": str(len(low)), f"Phases{word}Count": str(len(phases)),
                   f"Phases{word}FailingFirst": str(low[0]) if low else "--",
                   f"Phases{word}FailingLast": str(low[-1]) if low else "--",
                   f"Phases{word}WorstMm": format_fixed(1e3 * float(worst["min_altitude"]), 0.1),
                   f"Phases{word}WorstPhase": str(int(worst["phase"]))}
    per_phase = [r for r in runs if r["model"] == "course schedule" and int(r["phase"]) == 12]
    corners = [r for r in runs if str(r["corner"]) == "True" and int(r["phase"]) == 0
               and r["model"] == "unknown instants"]
    macros |= {"PhasesSeeds": str(len(per_phase)), "PhasesCornerRuns": str(len(corners)),
               "PhasesBelowUm": f"{1e6 * BELOW:g}"}
    return macros


def main(argv=None) -> dict:
    args, out = bc.command_line(__doc__, argv, "bench_push_phases", "smoke run: 2 phases, 1 seed",
                                ("--seeds", {"type": int, "default": None, "help": "per phase (default 20)"}),
                                ("--cost-seeds", {"type": int, "default": None, "help": "phase 0 (default 200)"}),
                                ("--macros", {"action": "store_true", "help": "only the macros, from the CSV"}))
    if args.macros:
        with open(out / "push_phases.csv", newline="") as f:
            runs = list(csv.DictReader(f))
        bc.write_macros(out / "push_phases_macros.tex", phase_macros(runs), "benchmarks/bench_push_phases.py")
        return {"output_dir": out}
    seeds, cost_seeds = args.seeds or (1 if args.quick else 20), args.cost_seeds or (1 if args.quick else 200)
    phases = (0, 12) if args.quick else tuple(range(25))
    plan, info, t0 = solve_looping(min_altitude=0.0), bc.machine_info(), time.perf_counter()
    tasks = _tasks(seeds, phases, cost_seeds)
    with ProcessPoolExecutor(max_workers=2) as pool:
        runs = map_chunks(partial(_chunk, plan), tasks, executor=pool, chunk_size=20)
    cost = {m: float(np.mean([r["rms"] for r in runs if r["model"] == m and r["phase"] == 0 and not r["corner"]]))
            for m in MODELS}
    bc.write_csv(out / "push_phases.csv", runs)
    bc.write_macros(out / "push_phases_macros.tex", phase_macros(runs), "benchmarks/bench_push_phases.py")
    rows = _summary(runs, phases)
    md = ["# The robust Bonus at every phase of the push period", "",
          bc.doc_paragraph(__doc__, 2, seeds=seeds, cost_seeds=cost_seeds + seeds), "", TABLE.markdown(rows), "",
          "Price of not knowing the instants, phase 0 (the course's), "
          f"{cost_seeds + seeds} seeds: mean RMS tracking error {cost['course schedule']:.4f} m (course schedule) "
          f"against {cost['unknown instants']:.4f} m (unknown instants), "
          f"+{100 * (cost['unknown instants'] / cost['course schedule'] - 1):.1f} %.", ""]
    bc.write_page(out / "push_phases.md", md, info, t0)
    return {"rows": rows, "cost": cost, "output_dir": out}


if __name__ == "__main__":
    main()
