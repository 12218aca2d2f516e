"""What each safeguard and fallback of the solver buys: every benchmark system solved with one of them off.

``python benchmarks/bench_safeguards.py [--quick] [--output-dir DIR]`` -> ``safeguards.md``, ``safeguards.csv``.

Part 1 (the looping, N = 250) and the Jacobians-only systems of ``bench_sqp`` from the same starts as there
(the looping from its flat initial guess, the others from the rollout of zero controls), each solved by the
library's default and by the default with one piece switched off: the Lagrangian Hessian (Gauss-Newton
instead), its inertia correction, its damping, the filter (merit line search instead), the interior-point
method, the active set's polish of a fallback's solution, and, with every QP to Clarabel, Clarabel's adaptive
tolerance. Then the RTI MPC (Part 2 and the robust Bonus, disturbed runs) with and without the polish, the
interior-point method, the warm start's drift rows (rows that became active in the last solve beyond its
shifted start) and the cache of the callback checks. Median wall time of ``reps`` solves (runs), interleaved.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import replace

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np
from bench_sqp_cases import JACOBIAN_SYSTEMS

from quadrotor_lib.course.disturbance import PushModel
from quadrotor_lib.course.looping import looping_initial_guess, looping_problem, solve_looping
from quadrotor_lib.course.mpc import MPCController
from quadrotor_lib.course.mpc_settings import MPC_ACTIVE_SET_ITERATIONS
from quadrotor_lib.course.simulator import fly
from quadrotor_lib.engine import receding_horizon
from quadrotor_lib.engine.solver import SQPOptions, make_qp_solver, solve_sqp
from quadrotor_lib.engine.solver.qp import QpsolversSolver

#: (label, options): the default, then one safeguard off each
SQP_VARIANTS = (
    ("default", SQPOptions()),
    ("Gauss-Newton Hessian (no Lagrangian candidates)", SQPOptions(hessian="gauss-newton")),
    ("no inertia correction", SQPOptions(inertia_delta_max=1e-12)),
    ("no damping", SQPOptions(damping_init=0.0)),
    ("merit line search (no filter)", SQPOptions(globalization="merit")),
    ("no interior-point method", SQPOptions(qp_solver=make_qp_solver("default", interior_point_iterations=0))),
    ("no polish", SQPOptions(qp_solver=make_qp_solver("default", polish=False))),
    ("Clarabel alone", SQPOptions(qp_solver="clarabel")),
    ("Clarabel alone, fixed tolerances", SQPOptions(qp_solver=QpsolversSolver("clarabel", adaptive_tolerance=False))),
)
SQP_TABLE = bc.Table([
    bc.Column("system", "system", text=str), bc.Column("variant", "variant", text=str),
    bc.Column("status", "status", text=str), bc.Column("iterations", "iterations", text=str),
    bc.Column("time [ms]", "ms"), bc.Column("x default", "ratio", text=lambda v: f"{v:.2f}"),
    bc.Column("rel. cost gap", "cost_gap", text=lambda v: f"{v:.1e}"),
])
MPC_TABLE = bc.Table([
    bc.Column("plan", "plan", text=str), bc.Column("variant", "variant", text=str),
    bc.Column("median step [ms]", "median_ms"), bc.Column("p99 step [ms]", "p99_ms"),
    bc.Column("mean KKT solves", "kkt", text=lambda v: f"{v:.2f}"),
    bc.Column("steps calling the backend [%]", "backend_pct", text=lambda v: f"{v:.2f}"),
    bc.Column("max |u - u_default| [N]", "max_du", text=lambda v: f"{v:.1e}"),
])


def _problems(quick: bool):
    """(name, problem, guess) of Part 1 and the Jacobians-only systems."""
    from quadrotor_lib.course.model import QuadrotorParams

    params = QuadrotorParams()
    looping = looping_problem(params, horizon=250)
    out = [("Part 1 looping N=250", looping, looping_initial_guess(looping, params))]
    for name, build, _, overrides, has_hessian in JACOBIAN_SYSTEMS[: 2 if quick else None]:
        problem = build(jacobians_only=True, **overrides) if has_hessian else build(**overrides)
        U0 = np.zeros((problem.horizon, problem.nu))
        out.append((name, problem, (problem.rollout(U0), U0)))
    return out


def sqp_rows(reps: int, quick: bool, progress=print) -> list[dict]:
    """One row per system and variant (module docstring)."""
    rows = []
    for name, problem, guess in _problems(quick):
        progress(f"{name}: {len(SQP_VARIANTS)} variants, {reps} rounds")
        times = {label: [] for label, _ in SQP_VARIANTS}
        results = {}
        for _ in range(reps):
            for label, opts in SQP_VARIANTS:
                t0 = time.perf_counter()
                results[label] = solve_sqp(problem, *guess, options=replace(opts, max_iterations=500))
                times[label].append(time.perf_counter() - t0)
        base = statistics.median(times["default"])
        cost = results["default"].cost
        for label, _ in SQP_VARIANTS:
            r, ms = results[label], 1e3 * statistics.median(times[label])
            rows.append(dict(system=name, variant=label, status=r.status.value, iterations=r.iterations, ms=ms,
                             ratio=ms / (1e3 * base), cost_gap=abs(r.cost - cost) / (1.0 + abs(cost))))
    return rows


class _NoDrift:
    """The receding-horizon core without the drift rows (patched for the measurement only)."""

    def __enter__(self):
        self.real = receding_horizon.RecedingHorizon._warm_start

        def warm(core, *args):
            core._drift = None
            return self.real(core, *args)

        receding_horizon.RecedingHorizon._warm_start = warm

    def __exit__(self, *exc):
        receding_horizon.RecedingHorizon._warm_start = self.real


def _flight(plan, min_altitude, seed: int, options: SQPOptions | None, *, no_drift=False, no_cache=False):
    mpc = MPCController(plan, min_altitude=min_altitude, **({"sqp_options": options} if options else {}))
    controller = mpc
    if no_cache:
        def controller(z, k):  # forget the callback check before every step
            for qp in mpc.core.qps.values():
                qp.checked_callbacks = None
            return mpc(z, k)
    if no_drift:
        with _NoDrift():
            flight = fly(np.zeros(6), controller, 250, pushes=PushModel.course(), seed=seed)
    else:
        flight = fly(np.zeros(6), controller, 250, pushes=PushModel.course(), seed=seed)
    return flight, mpc.stats


def mpc_rows(seeds: int, progress=print) -> list[dict]:
    """Per plan (Part 2, Bonus) and variant: step times, KKT solves, backend share, control change."""
    gn = {"hessian": "gauss-newton", "max_iterations": 20}
    budget = {"active_set_iterations": MPC_ACTIVE_SET_ITERATIONS}  # the MPC's default, as in its "default" row
    variants = (("default", None, {}),
                ("no polish", SQPOptions(**gn, qp_solver=make_qp_solver("default", polish=False, **budget)), {}),
                ("no interior-point method",
                 SQPOptions(**gn, qp_solver=make_qp_solver("default", interior_point_iterations=0, **budget)), {}),
                ("no drift rows", None, {"no_drift": True}), ("callbacks checked every step", None, {"no_cache": True}))
    rows = []
    for plan_name, plan, floor in (("Part 2", solve_looping(), None), ("Bonus", solve_looping(min_altitude=0.0), 0.0)):
        progress(f"{plan_name}: {len(variants)} MPC variants, {seeds} seeds")
        base = {s: _flight(plan, floor, s, None)[0] for s in range(seeds)}
        for label, options, flags in variants:
            times, kkt, backend_steps, steps, du = [], [], 0, 0, 0.0
            for s in range(seeds):
                flight, stats = _flight(plan, floor, s, options, **flags)
                times += stats.solve_time
                kkt += stats.kkt_solves
                summary = stats.summary()
                backend_steps, steps = backend_steps + summary["backend_steps"], steps + summary["steps"]
                du = max(du, float(np.abs(flight.controls - base[s].controls).max()))
            rows.append(dict(plan=plan_name, variant=label, median_ms=1e3 * float(np.median(times)),
                             p99_ms=1e3 * float(np.percentile(times, 99)), kkt=float(np.mean(kkt)),
                             backend_pct=100 * backend_steps / steps, max_du=du))
    return rows


def main(argv=None) -> dict:
    args, out = bc.command_line(__doc__, argv, "bench_safeguards", "smoke run: two systems, one round, one seed",
                                ("--reps", {"type": int, "default": None, "help": "rounds (default 5, quick 1)"}),
                                ("--seeds", {"type": int, "default": None, "help": "MPC seeds (default 5, quick 1)"}))
    reps, seeds = args.reps or (1 if args.quick else 5), args.seeds or (1 if args.quick else 5)
    info, t0 = bc.machine_info(), time.perf_counter()
    sqp, mpc = sqp_rows(reps, args.quick), mpc_rows(seeds)
    bc.write_csv(out / "safeguards.csv", [{"study": "sqp", **r} for r in sqp] + [{"study": "mpc", **r} for r in mpc])
    md = ["# What the safeguards buy", "", bc.doc_paragraph(__doc__, 2, reps=reps), "", "## SQP solves", "",
          SQP_TABLE.markdown(sqp), "",
          f"## RTI MPC ({seeds} disturbed runs of 250 steps per row, course pushes)", "", MPC_TABLE.markdown(mpc), ""]
    bc.write_page(out / "safeguards.md", md, info, t0)
    return {"sqp": sqp, "mpc": mpc, "output_dir": out}


if __name__ == "__main__":
    main()
