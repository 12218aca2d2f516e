"""The QPs the active-set method hands on, and the backend alone.

For every Jacobians-only system of ``bench_sqp``, one default SQP solve from the zero-control rollout
records the QPs that reach the interior-point method (those whose active set did not settle within
the default method's ``active_set_iterations``); each is then solved by the interior-point method and by
Clarabel through qpsolvers with the SQP's default options (median of ``reps`` timed solves of each),
and the two optima are compared. Then each system is solved once with Clarabel through qpsolvers *alone*
(``SQPOptions(qp_solver="clarabel")``: every QP to the backend), from the same start, against the default solver's cost.
"""

from __future__ import annotations

import time

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np
from bench_sqp_cases import JACOBIAN_SYSTEMS

from quadrotor_lib.engine.solver import SQPOptions, solve_sqp
from quadrotor_lib.engine.solver.qp.interior_point import InteriorPointSolver
from quadrotor_lib.engine.solver.qp.qpsolvers_backend import QpsolversSolver
from quadrotor_lib.engine.solver.sqp.globalization import THETA_MAX
from quadrotor_lib.engine.solver.sqp.hessian_policy import MAX_SKIP

FALLBACK_TABLE = bc.Table([
    bc.Column("system", "system", text=str),
    bc.Column("QPs", "qps", text=str),
    bc.Column("IPM iterations (median)", "ipm_iterations", text=lambda v: f"{v:.0f}"),
    bc.Column("IPM [ms] (median)", "ipm_ms"),
    bc.Column("Clarabel [ms] (median)", "clarabel_ms"),
    bc.Column("Clarabel / IPM", "ratio"),
    bc.Column("max rel. objective difference", "objective_gap", text=lambda v: f"{v:.1e}"),
])


def _systems(quick: bool):
    """``(name, problem)`` of the Jacobians-only systems (the cart-pole recovery alone when ``quick``)."""
    for name, build, _, overrides, has_hessian in JACOBIAN_SYSTEMS:
        if not quick or name == "cart-pole recovery":
            yield name, build(jacobians_only=True, **overrides) if has_hessian else build(**overrides)


def _objective(data, sol) -> float:
    return float(0.5 * sol.step @ (data.hessian_csc @ sol.step) + data.gradient @ sol.step
                 + data.soft_price * sol.slack.sum())


def _handed_on(problem) -> list:
    captured, real = [], InteriorPointSolver.solve

    def spy(self, data):
        captured.append(data)
        return real(self, data)

    InteriorPointSolver.solve = spy
    try:
        U0 = np.zeros((problem.horizon, problem.nu))
        solve_sqp(problem, problem.rollout(U0), U0, SQPOptions(max_iterations=500))
    finally:
        InteriorPointSolver.solve = real
    return captured


def _timed(solver, data, reps: int):
    times, sol = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        sol = solver.solve(data)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), sol


def run_fallback_qps(reps: int, quick: bool, progress=print) -> list[dict]:
    """One row per system whose SQP hands QPs on (module docstring)."""
    ipm, clarabel = InteriorPointSolver(), QpsolversSolver("clarabel")
    rows = []
    for name, problem in _systems(quick):
        qps = _handed_on(problem)
        if not qps:
            continue
        progress(f"{name}: {len(qps)} QPs handed on, interior point against Clarabel, {reps} solves each")
        ipm.solve(qps[0])  # compiled kernels loaded before timing
        t_ipm, t_cl, its, gaps = [], [], [], []
        for data in qps:
            ta, a = _timed(ipm, data, reps)
            tb, b = _timed(clarabel, data, reps)
            t_ipm.append(ta)
            t_cl.append(tb)
            its.append(a.effort.kkt_solves)
            if a.solved and b.solved:
                fa, fb = _objective(data, a), _objective(data, b)
                gaps.append(abs(fa - fb) / (1.0 + abs(fb)))
        rows.append(dict(system=name, qps=len(qps), ipm_iterations=float(np.median(its)),
                         ipm_ms=1e3 * float(np.median(t_ipm)), clarabel_ms=1e3 * float(np.median(t_cl)),
                         ratio=float(np.median(t_cl) / np.median(t_ipm)), solved=sum(np.isfinite(gaps)),
                         objective_gap=max(gaps, default=np.nan)))
    return rows


ALONE_TABLE = bc.Table([
    bc.Column("system", "system", text=str),
    bc.Column("status", "status", text=str),
    bc.Column("iterations", "iterations", text=str),
    bc.Column("default iterations", "default_iterations", text=str),
    bc.Column("time [ms]", "ms"),
    bc.Column("rel. cost difference to the default", "cost_gap", text=lambda v: f"{v:.1e}"),
])


def run_backend_alone(quick: bool, progress=print) -> list[dict]:
    """One row per system: Clarabel alone against the default solver (module docstring), one solve each."""
    rows = []
    for name, problem in _systems(quick):
        U0 = np.zeros((problem.horizon, problem.nu))
        X0 = problem.rollout(U0)
        progress(f"{name}: Clarabel alone")
        t0 = time.perf_counter()
        alone = solve_sqp(problem, X0, U0, SQPOptions(max_iterations=500, qp_solver="clarabel"))
        ms = 1e3 * (time.perf_counter() - t0)
        default = solve_sqp(problem, X0, U0, SQPOptions(max_iterations=500))
        rows.append(dict(system=name, status=alone.status.value, converged=alone.converged,
                         iterations=alone.iterations, default_iterations=default.iterations, ms=ms,
                         cost_gap=abs(alone.cost - default.cost) / (1.0 + abs(default.cost))))
    return rows


def fallback_markdown(rows: list[dict], reps: int, alone: list[dict] | None = None) -> list[str]:
    """The section of ``sqp_benchmark.md``."""
    return ["## QPs the active-set method hands on: interior point against Clarabel", "",
            bc.doc_paragraph(__doc__, 1, reps=reps),
            "",
            FALLBACK_TABLE.markdown(rows), ""] + ([
            "## Clarabel alone", "", "Every QP to Clarabel through qpsolvers (`qp_solver=\"clarabel\"`), one solve "
            "per system from the zero-control rollout, at most 500 iterations.", "", ALONE_TABLE.markdown(alone), ""]
            if alone else [])


def fallback_macros(rows: list[dict], alone: list[dict] | None = None) -> dict[str, str]:
    """Macros of the report: the medians over the systems' medians; how many systems Clarabel alone solves."""
    out = {"LagrangianMaxSkip": str(MAX_SKIP), "FilterThetaMax": f"{THETA_MAX:g}"}  # constants the report names
    if alone:
        out |= {"ClarabelAloneConverged": str(sum(r["converged"] for r in alone)),
                "ClarabelAloneSystems": str(len(alone))}
    if not rows:
        return out
    return out | {"FallbackQps": str(sum(r["qps"] for r in rows)),
            "FallbackIpmMs": bc.macro_value(float(np.median([r["ipm_ms"] for r in rows]))),
            "FallbackClarabelMs": bc.macro_value(float(np.median([r["clarabel_ms"] for r in rows]))),
            "FallbackRatioMin": bc.macro_value(min(r["ratio"] for r in rows)),
            "FallbackRatioMax": bc.macro_value(max(r["ratio"] for r in rows)),
            "FallbackObjectiveGap": bc.macro_value(max(r["objective_gap"] for r in rows), 2)}
