"""The QPs the active-set method hands on: the interior-point method against Clarabel on each of them.

For every Jacobians-only system of ``bench_sqp``, one default SQP solve from the zero-control rollout
records the QPs that reach the interior-point method (those whose active set did not settle within
``SQPOptions.active_set_iterations``); each is then solved by the interior-point method and by
Clarabel through qpsolvers with the SQP's default options (median of ``reps`` timed solves of each),
and the two optima are compared.
"""

from __future__ import annotations

import time

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np
from bench_sqp_cases import JACOBIAN_SYSTEMS

from quadrotor_lib.solver import SQPOptions, solve_sqp
from quadrotor_lib.solver.interior_point import InteriorPointSolver
from quadrotor_lib.solver.qpsolvers_backend import QpsolversSolver

FALLBACK_TABLE = bc.Table([
    bc.Column("system", "system", text=str),
    bc.Column("QPs", "qps", text=str),
    bc.Column("IPM iterations (median)", "ipm_iterations", text=lambda v: f"{v:.0f}"),
    bc.Column("IPM [ms] (median)", "ipm_ms"),
    bc.Column("Clarabel [ms] (median)", "clarabel_ms"),
    bc.Column("Clarabel / IPM", "ratio"),
    bc.Column("max rel. objective difference", "objective_gap", text=lambda v: f"{v:.1e}"),
])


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
    for name, build, _, overrides, has_hessian in JACOBIAN_SYSTEMS:
        if quick and name != "cart-pole recovery":
            continue
        qps = _handed_on(build(jacobians_only=True, **overrides) if has_hessian else build(**overrides))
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
            its.append(a.kkt_solves)
            if a.solved and b.solved:
                fa, fb = _objective(data, a), _objective(data, b)
                gaps.append(abs(fa - fb) / (1.0 + abs(fb)))
        rows.append(dict(system=name, qps=len(qps), ipm_iterations=float(np.median(its)),
                         ipm_ms=1e3 * float(np.median(t_ipm)), clarabel_ms=1e3 * float(np.median(t_cl)),
                         ratio=float(np.median(t_cl) / np.median(t_ipm)), solved=sum(np.isfinite(gaps)),
                         objective_gap=max(gaps, default=np.nan)))
    return rows


def fallback_markdown(rows: list[dict], reps: int) -> list[str]:
    """The section of ``sqp_benchmark.md``."""
    return ["## QPs the active-set method hands on: interior point against Clarabel", "",
            __doc__.split("\n\n", 1)[1].replace("``reps``", str(reps)).replace("``", "`").replace("\n", " ").strip(),
            "",
            FALLBACK_TABLE.markdown(rows), ""]


def fallback_macros(rows: list[dict]) -> dict[str, str]:
    """Macros of the report: the medians over the systems' medians."""
    if not rows:
        return {}
    return {"FallbackQps": str(sum(r["qps"] for r in rows)),
            "FallbackIpmMs": bc.macro_value(float(np.median([r["ipm_ms"] for r in rows]))),
            "FallbackClarabelMs": bc.macro_value(float(np.median([r["clarabel_ms"] for r in rows]))),
            "FallbackRatioMin": bc.macro_value(min(r["ratio"] for r in rows)),
            "FallbackRatioMax": bc.macro_value(max(r["ratio"] for r in rows)),
            "FallbackObjectiveGap": bc.macro_value(max(r["objective_gap"] for r in rows), 1)}
