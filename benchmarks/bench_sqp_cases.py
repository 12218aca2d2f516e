"""The cases of ``bench_sqp.py``: the solvers and systems it compares, how a case is timed, the row helpers."""

from __future__ import annotations

import statistics
import time

import numpy as np
from reference_solvers import solve_slsqp

from quadrotor_lib.engine import examples as systems
from quadrotor_lib.engine.solver import BACKEND_DEFAULT_OPTIONS, SQPOptions, make_qp_solver, solve_sqp

HORIZONS = (250, 100, 50)
SLSQP_HORIZONS = (100, 50)
# qpsolvers backends of the SQP at N=250, with the options the library uses for them by
# default (BACKEND_DEFAULT_OPTIONS). The SQP rejects a QP step whose equality residual exceeds
# 1e-6 (1 + |b|): first-order OSQP and ProxQP at their *own* default tolerances (1e-3 and
# 1e-5 absolute, passed explicitly below) fail that test on the first QP.
BACKENDS = (
    ("clarabel", {}),
    ("osqp", BACKEND_DEFAULT_OPTIONS["osqp"]),
    ("piqp", {}),
    ("proxqp", BACKEND_DEFAULT_OPTIONS["proxqp"]),
)
DEFAULT_TOLERANCE_CHECKS = (("osqp", {"eps_abs": 1e-3, "eps_rel": 1e-3}), ("proxqp", {"eps_abs": 1e-5}))
BACKEND_NAMES = {"clarabel": "Clarabel", "osqp": "OSQP", "piqp": "PIQP", "proxqp": "ProxQP"}


# IPOPT stopped by our SQP's test: its scaled optimality error (eq. 5 of Waechter & Biegler, the scaling our
# stationarity and complementarity use) at our tol_stationarity, its constraint violation at our tol_primal
SQP_TOLERANCES = {"tol": SQPOptions().tol_stationarity, "options": {"constr_viol_tol": SQPOptions().tol_primal}}


def violations(problem, X, U) -> tuple[float, float]:
    """Largest Euler defect (incl. the initial condition) and largest bound violation."""
    X, U = np.asarray(X, dtype=float), np.asarray(U, dtype=float)
    defect = float(np.abs(problem.dynamics_defects(X, U)).max())
    bound = max(float(problem.control_bound_violation(U).max(initial=0.0)),
                float(problem.state_bound_violation(X).max(initial=0.0)))
    return defect, bound


class Case:
    """One timed configuration: ``fn()`` returns a solver result; ``reps`` timed calls."""

    def __init__(self, name: str, fn, reps: int) -> None:
        self.name, self.fn, self.reps = name, fn, reps
        self.times: list[float] = []
        self.results: list = []


def run_interleaved(cases: list[Case], progress=print) -> None:
    """One untimed warm-up call per case, then the timed calls round-robin over the cases,
    so that a burst of load from other work on the machine hits every solver alike."""
    for c in cases:
        c.fn()
    for k in range(max(c.reps for c in cases)):
        progress(f"  round {k + 1}: " + ", ".join(c.name for c in cases if k < c.reps))
        for c in cases:
            if k < c.reps:
                t0 = time.perf_counter()
                c.results.append(c.fn())
                c.times.append(time.perf_counter() - t0)


def median_run(times, results):
    """The run whose time is the (lower) median, and the median time."""
    order = np.argsort(times)
    k = order[(len(times) - 1) // 2]
    return results[k], statistics.median(times)


def base_row(solver: str, label: str, horizon: int, times, problem, X, U, u_ipopt) -> dict:
    defect, bound = violations(problem, X, U)
    return {
        "solver": solver,
        "label": label,
        "horizon": horizon,
        "runs": len(times),
        "time_ms": 1e3 * statistics.median(times),
        "time_min_ms": 1e3 * min(times),
        "time_max_ms": 1e3 * max(times),
        "cost": problem.objective(X, U),
        "max_defect": defect,
        "max_bound_violation": bound,
        "max_violation": max(defect, bound),
        "max_du_ipopt": float(np.abs(np.asarray(U) - u_ipopt).max()) if u_ipopt is not None else float("nan"),
    }


def ipopt_row(problem, case: Case, build: float, label: str = "IPOPT (MUMPS)",
              u_ref=None) -> tuple[dict, object]:
    """The row of an IPOPT case; ``u_ref``: the controls its ``max_du_ipopt`` compares with (default its own)."""
    res, _ = median_run(case.times, case.results)
    row = base_row("ipopt", label, problem.horizon, case.times, problem, res.states, res.controls,
                   res.controls if u_ref is None else u_ref)
    row.update(qp_solver="", qp_options="", hessian="exact", iterations=res.iterations, status=res.status,
               converged=res.success, build_ms=1e3 * build, internal_solve_ms=1e3 * res.solve_time)
    return row, res


def sqp_case(problem, guess, reps: int, qp_solver="clarabel", qp_options=None, hessian="exact",
             active_set=True) -> Case:
    settings = dict(qp_options or {})  # the backend's; behind the structured methods, or alone
    solver = (make_qp_solver("default", backend=qp_solver, backend_options=settings) if active_set
              else make_qp_solver(qp_solver, **settings))
    opts = SQPOptions(qp_solver=solver, hessian=hessian)
    return Case(f"SQP {hessian} {qp_solver}", lambda: solve_sqp(problem, *guess, options=opts), reps)


def backend_label(qp_solver: str, active_set: bool) -> str:
    """'active set, IPM, Clarabel' (the default cascade) or 'Clarabel only' (every QP to the backend)."""
    name = BACKEND_NAMES.get(qp_solver, qp_solver)
    return f"active set, IPM, {name}" if active_set else f"{name} only"


def ipm_qps(result) -> int:
    """Iterations whose QP the interior-point method solved (the active-set method did not settle)."""
    return int(sum(h.qp_status.startswith("interior point") for h in result.history))


def sqp_row(problem, case: Case, u_ipopt, qp_solver="clarabel", qp_options=None, hessian="exact",
            label=None, active_set=True) -> tuple[dict, object]:
    res, _ = median_run(case.times, case.results)
    hess = "Gauss--Newton" if hessian == "gauss-newton" else "exact"
    label = label or f"SQP {hess} ({backend_label(qp_solver, active_set)})"
    row = base_row("sqp", label, problem.horizon, case.times, problem, res.states, res.controls, u_ipopt)
    tb = res.time_breakdown()
    row.update(
        qp_solver=qp_solver, qp_options=repr(dict(qp_options or {})), hessian=hessian, iterations=res.iterations,
        active_set=active_set, kkt_solves=int(sum(h.kkt_solves for h in res.history)), ipm_qps=ipm_qps(res),
        status=res.status, converged=res.converged, qp_solves=int(sum(h.qp_solves for h in res.history)),
        hessian_fallbacks=int(sum(h.hessian_fallback for h in res.history)),
        internal_solve_ms=1e3 * res.solve_time, qp_ms=1e3 * tb["qp"], assembly_ms=1e3 * tb["assembly"],
        line_search_ms=1e3 * tb["line_search"], other_ms=1e3 * tb["other"],
        message=res.message,
    )
    return row, res


def bench_slsqp(problem, guess, u_ipopt) -> dict:
    t0 = time.perf_counter()
    res = solve_slsqp(problem, *guess)
    elapsed = time.perf_counter() - t0
    row = base_row("slsqp", "SLSQP (SciPy)", problem.horizon, [elapsed], problem, res.states, res.controls, u_ipopt)
    row.update(qp_solver="", qp_options="", hessian="BFGS", iterations=res.iterations, status=res.status,
               converged=res.success, internal_solve_ms=1e3 * res.solve_time)
    return row


# ----------------------------------------------------------------------------- the run


JACOBIAN_SYSTEMS = (  # (name, builder, CasADi system, builder overrides, hand-written Hessian)
    ("pendulum swing-up", systems.pendulum, "pendulum", {}, True),
    ("cart-pole swing-up", systems.cartpole, "cart-pole", {}, True),
    ("cart-pole recovery", systems.cartpole, "cart-pole",
     {"x0": np.array([0.6, np.pi - 0.6, 0.0, 0.0]), "horizon": 40}, True),
    # chosen before any tuning (issue 21): a shorter swing-up, an acrobot, and state bounds active on many knots
    ("cart-pole swing-up N=60", systems.cartpole, "cart-pole", {"horizon": 60}, True),
    ("acrobot swing-up", systems.acrobot, "acrobot", {}, False),
    ("unicycle lane change", systems.unicycle, "unicycle", {}, False),
)
# chosen before any change of the issue-33 session, never tuned on: other starts and horizons of the systems above,
# run with the library default only and kept out of the report's table (the Jacobians-only target's generality)
HELD_OUT_SYSTEMS = (
    ("cart-pole recovery, other start, N=50", systems.cartpole, "cart-pole",
     {"x0": np.array([-0.4, np.pi + 0.8, 0.3, 0.0]), "horizon": 50}, True),
    ("cart-pole swing-up N=100", systems.cartpole, "cart-pole", {"horizon": 100}, True),
    ("pendulum swing-up N=60", systems.pendulum, "pendulum", {"horizon": 60}, True),
    ("acrobot swing-up N=60", systems.acrobot, "acrobot", {"horizon": 60}, False),
    ("acrobot swing-up N=100", systems.acrobot, "acrobot", {"horizon": 100}, False),
    ("unicycle lane change N=50", systems.unicycle, "unicycle", {"horizon": 50}, False),
    ("unicycle lane change N=80", systems.unicycle, "unicycle", {"horizon": 80}, False),
)
JACOBIAN_REP_FACTOR = 3  # the Jacobians-only problems are short and their ratio to IPOPT is the target: more rounds
JACOBIAN_MACRO_KEYS = {"pendulum swing-up": "Pendulum", "cart-pole swing-up": "Cartpole",
                       "cart-pole recovery": "Recovery", "cart-pole swing-up N=60": "CartpoleShort",
                       "acrobot swing-up": "Acrobot", "unicycle lane change": "Unicycle"}
# (variant, Hessian, globalization, name in the report's table, word in its macros): the library
# default (auto, filter), then the alternatives
JACOBIAN_VARIANTS = (
    ("auto", "auto", "filter", "SQP auto", "Auto"),
    ("gauss-newton", "gauss-newton", "filter", "SQP Gauss--Newton", "GN"),
    ("exact", "exact", "filter", "SQP exact", "Exact"),
    ("auto, merit", "auto", "merit", "SQP auto, merit line search", "Merit"),
)


def find(rows, solver, N, qp_solver=None, hessian=None, default_check=False, active_set=True):
    for r in rows:
        if (r["solver"] == solver and r["horizon"] == N and (qp_solver is None or r.get("qp_solver") == qp_solver)
                and (hessian is None or r.get("hessian") == hessian)
                and (solver != "sqp" or bool(r.get("active_set")) == active_set)
                and bool(r.get("default_tolerance_check")) == default_check):
            return r
    return None


# ----------------------------------------------------------------------------- outputs
CSV_FIELDS = [
    "system", "solver", "label", "horizon", "qp_solver", "qp_options", "hessian", "runs", "time_ms", "time_min_ms",
    "time_max_ms", "time_over_ipopt", "time_over_sqp", "iterations", "qp_solves", "hessian_fallbacks", "status",
    "converged", "cost", "max_defect", "max_bound_violation", "max_violation", "max_du_ipopt", "build_ms",
    "internal_solve_ms", "qp_ms", "assembly_ms", "line_search_ms", "other_ms", "default_tolerance_check",
    "inertia_corrections", "iterations_over_exact", "active_set", "kkt_solves", "ipm_qps", "variant", "globalization",
    "ratio_round_q1", "ratio_round_q3",
]


def breakdown(row) -> dict[str, float]:
    total = row["internal_solve_ms"]
    parts = {k: row[f"{k}_ms"] for k in ("qp", "assembly", "line_search", "other")}
    return {**parts, "total": total, **{f"{k}_share": 100.0 * v / total for k, v in parts.items()}}


def main_table_rows(rows):
    ordered = []
    for N in HORIZONS:
        group = [r for r in rows if r["horizon"] == N and r["solver"] == "sqp" and r["hessian"] == "exact"
                 and not r.get("default_tolerance_check")]
        group += [r for r in rows if r["horizon"] == N and r["solver"] == "sqp" and r["hessian"] == "gauss-newton"]
        group += [r for r in rows if r["horizon"] == N and r["solver"] in ("ipopt", "ipopt_matched", "slsqp")]
        ordered.append(group)
    return ordered


def status_text(r) -> str:
    if r["converged"]:
        return "converged"
    return "acceptable" if str(r["status"]) == "acceptable" else f"FAILED: {r['status']}"


TIME_TARGET = 1.5  # issue 21: every Jacobians-only system within 1.5 times IPOPT's wall time


def target_verdict(row: dict) -> str:
    """Words for the report on how the rounds of ``row`` stand against :data:`TIME_TARGET` (quartiles and median)."""
    q1, median, q3 = row["ratio_round_q1"], row["time_over_ipopt"], row["ratio_round_q3"]
    if q3 <= TIME_TARGET:
        return "met in at least three rounds of four"
    if median <= TIME_TARGET:
        return "met in the median but not in the upper quartile of the rounds"
    if q1 <= TIME_TARGET:
        return "missed in the median, met only in the lower quartile of the rounds"
    return f"missed in more than three rounds of four (even the lower quartile exceeds {TIME_TARGET:g})"
