"""Guesses whose first QP is infeasible: the elastic phase against IPOPT.

The Van der Pol oscillator of ``quadrotor_lib/examples_jacobians.py`` under a hard lower bound on
:math:`x_2` that the rollout of zero controls violates, from that rollout: with :math:`x_2 \\ge -0.6`
the problem is feasible, with :math:`x_2 \\ge -0.25` IPOPT detects it infeasible. Our SQP (``hessian="auto"``,
at most 500 iterations) and IPOPT (tol 1e-8) in ``reps`` interleaved rounds, median times.
"""

from __future__ import annotations

from collections.abc import Callable

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np
from bench_sqp_cases import Case, median_run, run_interleaved, violations
from reference_solvers import IpoptOCP

from quadrotor_lib.engine import examples as systems
from quadrotor_lib.engine.solver import SQPOptions, solve_sqp
from quadrotor_lib.engine.solver.sqp import elastic

__all__ = ["ELASTIC_TABLE", "elastic_macros", "elastic_markdown", "run_elastic"]

VARIANTS = ((-0.6, "Feasible"), (-0.25, "Infeasible"))  # x2_min, macro word

ELASTIC_TABLE = bc.Table([
    bc.Column("x2 bound", "x2_min", text=lambda v: f"{v:g}"),
    bc.Column("solver", "solver", text=str),
    bc.Column("status", "status", text=str),
    bc.Column("iterations", "iterations", text=str),
    bc.Column("time [ms]", "ms"),
    bc.Column("cost", "cost", text=lambda v: f"{v:.6f}"),
    bc.Column("max bound violation", "violation", text=lambda v: f"{v:.1e}"),
    bc.Column("max abs(u - u_IPOPT)", "du", text=lambda v: "" if v is None else f"{v:.1e}"),
    bc.Column("elastic price rho", "rho", text=lambda v: "" if v is None else f"{v:.3g}"),
])


def run_elastic(reps: int, progress: Callable[[str], None] = print) -> list[dict]:
    """Two rows (IPOPT, SQP) per bound of :data:`VARIANTS` (module docstring)."""
    rows = []
    for x2_min, word in VARIANTS:
        problem = systems.van_der_pol(x2_min)
        U0 = np.zeros((problem.horizon, problem.nu))
        guess = (problem.rollout(U0), U0)
        nlp = IpoptOCP(problem, systems.casadi_dynamics(problem.name), tol=1e-8)
        ipopt = Case("IPOPT", lambda p=problem, g=guess, nlp=nlp: nlp.solve(p.x0, p.x_ref, p.u_ref, *g), reps)
        sqp = Case("SQP", lambda p=problem, g=guess: solve_sqp(p, *g, SQPOptions(max_iterations=500)), reps)
        progress(f"van der Pol, x2 >= {x2_min:g}: IPOPT and SQP (elastic phase), {reps} interleaved rounds")
        run_interleaved([ipopt, sqp], progress)
        (ires, ims), (sres, sms) = median_run(ipopt.times, ipopt.results), median_run(sqp.times, sqp.results)
        for solver, res, ms in (("IPOPT", ires, 1e3 * ims), ("SQP", sres, 1e3 * sms)):
            rows.append(dict(
                x2_min=x2_min, word=word, solver=solver, ms=ms, iterations=res.iterations, cost=float(res.cost),
                status=res.status if solver == "IPOPT" else res.status.value,
                violation=violations(problem, res.states, res.controls)[1],
                du=None if solver == "IPOPT" else float(np.abs(res.controls - ires.controls).max()),
                rho=None if solver == "IPOPT" else res.elastic_penalty))
    return rows


def elastic_markdown(rows: list[dict], reps: int) -> list[str]:
    """The section of ``sqp_benchmark.md``."""
    text = __doc__.split("\n\n", 1)[1].replace("``reps``", str(reps)).replace(":math:", "").replace("``", "`")
    return ["## A first QP infeasible: the elastic phase", "", text.replace("\n", " ").replace("\\\\", "\\").strip(),
            "", ELASTIC_TABLE.markdown(rows), ""]


def elastic_macros(rows: list[dict]) -> dict[str, str]:
    """``Elastic{Feasible,Infeasible}{Sqp,Ipopt}{Status,Iterations,Ms}``, the bounds, the ratio, the gap, the
    price and the constants of the method."""
    out = {f"Elastic{word}Bound": f"\\ensuremath{{{x2_min:g}}}" for x2_min, word in VARIANTS}
    out |= {"ElasticRaise": f"{elastic.RAISE:g}", "ElasticMaxRaises": str(elastic.MAX_RAISES)}
    for r in rows:
        key = f"Elastic{r['word']}{'Sqp' if r['solver'] == 'SQP' else 'Ipopt'}"
        out |= {f"{key}Status": r["status"].replace("_", " "), f"{key}Iterations": str(r["iterations"]),
                f"{key}Ms": bc.macro_value(r["ms"])}
    by = {(r["word"], r["solver"]): r for r in rows}
    feasible = by.get(("Feasible", "SQP"))
    if feasible:
        out |= {"ElasticFeasibleRatio": bc.macro_value(feasible["ms"] / by[("Feasible", "IPOPT")]["ms"], 2),
                "ElasticFeasibleMaxDu": bc.macro_value(feasible["du"], 1),
                "ElasticFeasibleRho": bc.macro_value(feasible["rho"], 3)}
    return out
