#!/usr/bin/env python
"""Part-1 benchmark: our sparse SQP against IPOPT and SLSQP on the looping problem.

Run from the repository root::

    python benchmarks/bench_sqp.py            # full run -> benchmarks/results/
    python benchmarks/bench_sqp.py --quick    # smoke run (2 repetitions) -> a temporary folder

Every solver starts from :func:`~quadrotor_lib.looping.looping_initial_guess`. Wall time
is the median of several runs after one untimed warm-up run, the runs of all SQP variants
and IPOPT at one horizon interleaved round-robin; IPOPT's NLP is built once
per horizon and its build time is excluded (reported separately). SLSQP is run once, at
N=50 and N=100 only: the same problem with a shorter horizon (the loop starts at t=1 s and
takes 2.5 s, so N=50, i.e. 2 s, holds only part of it and N=100 ends before the exit hover),
as a size comparison; our SQP and IPOPT are run at the same sizes so the ratios compare
equal problems. Constraint violations and costs are recomputed from each solver's
returned trajectory with our model (``problem.dynamics_defects``, bound violations).

A second part runs systems *without* a hand-written Hessian (``quadrotor_lib/examples.py``):
the pendulum swing-up, the cart-pole swing-up and a cart-pole recovery from a tilted
state, each with ``hessian="auto"`` (finite differences of the Jacobians),
``"gauss-newton"`` and ``"exact"`` (the hand-written Hessian) against IPOPT from the same
start (the rollout of zero controls), interleaved like the looping runs.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np
from reference_solvers import IpoptOCP, solve_slsqp

from quadrotor_lib import examples as systems
from quadrotor_lib.looping import looping_initial_guess, looping_problem
from quadrotor_lib.model import QuadrotorParams
from quadrotor_lib.solver import BACKEND_DEFAULT_OPTIONS, SQPOptions, solve_sqp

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


def ipopt_row(problem, case: Case, build: float) -> tuple[dict, object]:
    res, _ = median_run(case.times, case.results)
    row = base_row("ipopt", "IPOPT (MUMPS)", problem.horizon, case.times, problem, res.states, res.controls,
                   res.controls)
    row.update(qp_solver="", qp_options="", hessian="exact", iterations=res.iterations, status=res.status,
               converged=res.success, build_ms=1e3 * build, internal_solve_ms=1e3 * res.solve_time)
    return row, res


def sqp_case(problem, guess, reps: int, qp_solver="clarabel", qp_options=None, hessian="exact",
             active_set=True) -> Case:
    opts = SQPOptions(qp_solver=qp_solver, qp_options=dict(qp_options or {}), hessian=hessian,
                      **({} if active_set else {"active_set_iterations": 0}))
    return Case(f"SQP {hessian} {qp_solver}", lambda: solve_sqp(problem, *guess, options=opts), reps)


def backend_label(qp_solver: str, active_set: bool) -> str:
    """'active set, Clarabel' (the default path) or 'Clarabel only' (every QP to the backend)."""
    name = BACKEND_NAMES.get(qp_solver, qp_solver)
    return f"active set, {name}" if active_set else f"{name} only"


def sqp_row(problem, case: Case, u_ipopt, qp_solver="clarabel", qp_options=None, hessian="exact",
            label=None, active_set=True) -> tuple[dict, object]:
    res, _ = median_run(case.times, case.results)
    hess = "Gauss--Newton" if hessian == "gauss-newton" else "exact"
    label = label or f"SQP {hess} ({backend_label(qp_solver, active_set)})"
    row = base_row("sqp", label, problem.horizon, case.times, problem, res.states, res.controls, u_ipopt)
    tb = res.time_breakdown()
    row.update(
        qp_solver=qp_solver, qp_options=repr(dict(qp_options or {})), hessian=hessian, iterations=res.iterations,
        active_set=active_set, kkt_solves=int(sum(h.kkt_solves for h in res.history)),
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
def run(reps: int, slsqp_horizons, progress=print) -> dict:
    params = QuadrotorParams()
    rows, ipopt_rows, main = [], {}, {}
    for N in HORIZONS:
        problem = looping_problem(params, horizon=N)
        guess = looping_initial_guess(problem, params)
        t0 = time.perf_counter()
        nlp = IpoptOCP(problem, params)
        build = time.perf_counter() - t0
        ipopt = Case("IPOPT", lambda nlp=nlp, problem=problem, guess=guess: nlp.solve(
            problem.x0, problem.x_ref, problem.u_ref, *guess), reps)
        # (kind, qp_solver, qp_options, hessian, active set path, case); the backends compare with
        # every QP sent to them (active_set_iterations=0)
        configs = [("main", "clarabel", {}, "exact", True, sqp_case(problem, guess, reps))]
        if N == 250:
            configs += [("main", q, o, "exact", False, sqp_case(problem, guess, reps, q, o, active_set=False))
                        for q, o in BACKENDS]
        configs.append(("main", "clarabel", {}, "gauss-newton", True,
                        sqp_case(problem, guess, reps, hessian="gauss-newton")))
        if N == 250:
            configs += [("default", q, o, "exact", False, sqp_case(problem, guess, 1, q, o, active_set=False))
                        for q, o in DEFAULT_TOLERANCE_CHECKS]
        progress(f"N={N}: IPOPT and SQP, {reps} interleaved rounds")
        run_interleaved([ipopt] + [c[-1] for c in configs], progress)
        irow, ires = ipopt_row(problem, ipopt, build)
        ipopt_rows[N] = irow
        for kind, q, o, hess, active, case in configs:
            label = f"SQP exact ({BACKEND_NAMES[q]} only, default tolerances)" if kind == "default" else None
            row, res = sqp_row(problem, case, ires.controls, q, o, hess, label=label, active_set=active)
            if kind == "default":
                row["default_tolerance_check"] = True
            elif q == "clarabel" and hess == "exact" and active:
                main[N] = (row, res)
            rows.append(row)
        rows.append(irow)
        if N in slsqp_horizons:
            progress(f"N={N}: SLSQP (1 run)")
            rows.append(bench_slsqp(problem, guess, ires.controls))
    for r in rows:
        ip = ipopt_rows[r["horizon"]]
        r["time_over_ipopt"] = r["time_ms"] / ip["time_ms"]
        r["time_over_sqp"] = r["time_ms"] / main[r["horizon"]][0]["time_ms"]
    return {"rows": rows, "ipopt": ipopt_rows, "main": main, "reps": reps}


# systems without a hand-written Hessian: (name, builder, CasADi system, builder overrides)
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


def run_jacobian_systems(reps: int, quick: bool, progress=print) -> list[dict]:
    """Rows of the Jacobians-only comparison (see the module docstring)."""
    rows = []
    for name, build, casadi_name, overrides, has_hessian in JACOBIAN_SYSTEMS:
        if quick and name not in ("pendulum swing-up", "cart-pole recovery"):
            continue
        variants = [v for v in JACOBIAN_VARIANTS if has_hessian or v[1] != "exact"]
        problems = {v: build(jacobians_only=h != "exact", **overrides) if has_hessian else build(**overrides)
                    for v, h, *_ in variants}
        problem = problems["exact" if has_hessian else "auto"]
        U0 = np.zeros((problem.horizon, problem.nu))
        guess = (problem.rollout(U0), U0)
        nlp = IpoptOCP(problem, systems.casadi_dynamics(casadi_name), tol=1e-8)
        ipopt = Case("IPOPT", lambda nlp=nlp, p=problem, g=guess: nlp.solve(p.x0, p.x_ref, p.u_ref, *g), reps)
        cases = {v: Case(f"SQP {v}", lambda p=problems[v], h=h, gl=gl, g=guess: solve_sqp(
            p, *g, options=SQPOptions(hessian=h, globalization=gl, max_iterations=500)), reps)
            for v, h, gl, *_ in variants}
        progress(f"{name}: IPOPT and SQP ({'; '.join(cases)}), {reps} interleaved rounds")
        run_interleaved([ipopt, *cases.values()], progress)
        ires, it_ms = median_run(ipopt.times, ipopt.results)
        irow = base_row("ipopt", "IPOPT (MUMPS)", problem.horizon, ipopt.times, problem, ires.states, ires.controls,
                        ires.controls)
        irow.update(system=name, hessian="exact", iterations=ires.iterations, status=ires.status,
                    converged=ires.success, time_over_ipopt=1.0)
        rows.append(irow)
        exact_iterations = None
        for (v, h, gl, *_), case in zip(variants, cases.values(), strict=True):
            res, t_ms = median_run(case.times, case.results)
            label = f"SQP {h} (active set, Clarabel{', merit line search' if gl == 'merit' else ''})"
            row = base_row("sqp", label, problem.horizon, case.times, problem, res.states, res.controls, ires.controls)
            tb = res.time_breakdown()
            per_round = np.asarray(case.times) / np.asarray(ipopt.times)  # the same interleaved round
            row.update(ratio_round_q1=float(np.percentile(per_round, 25)),
                       ratio_round_q3=float(np.percentile(per_round, 75)))
            row.update(system=name, qp_solver="clarabel", hessian=h, variant=v, globalization=gl,
                       iterations=res.iterations, active_set=True,
                       kkt_solves=int(sum(x.kkt_solves for x in res.history)),
                       status=str(res.status), converged=res.converged,
                       qp_solves=int(sum(x.qp_solves for x in res.history)),
                       hessian_fallbacks=int(sum(x.hessian_fallback for x in res.history)),
                       inertia_corrections=int(sum(x.inertia_delta > 0 for x in res.history)),
                       internal_solve_ms=1e3 * res.solve_time, qp_ms=1e3 * tb["qp"], assembly_ms=1e3 * tb["assembly"],
                       line_search_ms=1e3 * tb["line_search"], other_ms=1e3 * tb["other"],
                       time_over_ipopt=t_ms / it_ms)
            if v == "exact":
                exact_iterations = res.iterations
            rows.append(row)
        for r in rows[-len(cases):]:
            r["iterations_over_exact"] = r["iterations"] / max(exact_iterations, 1) if exact_iterations else None
    return rows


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
    "inertia_corrections", "iterations_over_exact", "active_set", "kkt_solves", "variant", "globalization",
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
        group += [r for r in rows if r["horizon"] == N and r["solver"] in ("ipopt", "slsqp")]
        ordered.append(group)
    return ordered


def status_text(r) -> str:
    if r["converged"]:
        return "converged"
    return "acceptable" if str(r["status"]) == "acceptable" else f"FAILED: {r['status']}"


def write_outputs(out: Path, data: dict, info: dict, wall: float) -> dict[str, str]:
    rows, reps = data["rows"], data["reps"]
    jac_rows = data.get("jacobian_rows", [])
    bc.write_csv(out / "sqp_benchmark.csv", [{"system": "looping", **r} for r in rows] + jac_rows, CSV_FIELDS)
    groups = main_table_rows(rows)

    # ---------------------------------------------------------------- markdown
    md = ["# Part 1: SQP benchmark on the looping problem", ""]
    md += [
        f"Median wall time of {reps} runs (after one untimed warm-up run; the runs of all SQP variants and IPOPT "
        "at one N interleaved round-robin, so load bursts from other work hit all alike) for SQP and IPOPT, "
        "one run for SLSQP, "
        "all from `looping_initial_guess`. IPOPT: CasADi SX NLP with MUMPS, built once per horizon; the build "
        "time is **excluded** from its time (column *build*). SLSQP is run at N=50 and N=100 only: the same "
        "problem at a shorter horizon (N=50 is 2 s, the loop starts at 1 s and lasts 2.5 s, so it does not fit; "
        "N=100 ends before the exit hover): a size comparison, not the looping itself. Cost, violation "
        "(largest Euler defect or bound violation, recomputed with our model) and max |u - u_IPOPT| "
        "(IPOPT at the same N) are those of the returned trajectory.",
        "",
        "## Solvers",
        "",
    ]
    header = ["solver", "N", "time [ms]", "min-max [ms]", "x IPOPT", "iterations", "status", "cost",
              "max defect", "max bound viol.", "max abs(u - u_IPOPT) [N]", "build [ms]"]
    body = []
    for g in groups:
        for r in g:
            body.append([r["label"], r["horizon"], bc.fmt(r["time_ms"]),
                         f"{bc.fmt(r['time_min_ms'])}-{bc.fmt(r['time_max_ms'])}", bc.fmt(r["time_over_ipopt"]),
                         r["iterations"], status_text(r), bc.fmt(r["cost"], 7), bc.fmt(r["max_defect"], 2),
                         bc.fmt(r["max_bound_violation"], 2),
                         bc.fmt(r["max_du_ipopt"], 2), bc.fmt(r.get("build_ms"))])
    md += [bc.markdown_table(header, body), ""]
    md += ["IPOPT's bound violation of about 1e-7 is its default `bound_relax_factor` (1e-8, relative): it "
           "relaxes the thrust bounds slightly; our SQP and SLSQP keep them exactly.", ""]
    fails = [r for r in rows if r.get("default_tolerance_check")]
    if fails:
        md += ["Backends at their **default** tolerances (one run each, N=250):", ""]
        md += [bc.markdown_table(["solver", "time [ms]", "iterations", "status", "message"],
                                 [[r["label"], bc.fmt(r["time_ms"]), r["iterations"], status_text(r),
                                   r.get("message", "")] for r in fails]), ""]
    md += ["Options of the backends above: "
           + "; ".join(f"{q}: `{o or 'defaults'}`" for q, o in BACKENDS) + ".", ""]

    m250, m100, m50 = (data["main"][N][0] for N in (250, 100, 50))
    ip250, ip100, ip50 = (data["ipopt"][N] for N in (250, 100, 50))
    sl100, sl50 = find(rows, "slsqp", 100), find(rows, "slsqp", 50)
    md += ["## Ratios (same run, same N)", ""]
    ratio_rows = [["SQP / IPOPT", N, bc.fmt(data["main"][N][0]["time_ms"] / data["ipopt"][N]["time_ms"])]
                  for N in HORIZONS]
    for N, sl in ((100, sl100), (50, sl50)):
        if sl is not None:
            ratio_rows.append(["SLSQP / SQP", N, bc.fmt(sl["time_ms"] / data["main"][N][0]["time_ms"])])
            ratio_rows.append(["SLSQP / IPOPT", N, bc.fmt(sl["time_ms"] / data["ipopt"][N]["time_ms"])])
    md += [bc.markdown_table(["ratio of wall times", "N", "value"], ratio_rows), ""]

    md += ["## Where the time goes in our SQP (N=250, the median run)", "",
           "From `SQPResult.time_breakdown()`: *qp* is the QP solves (active-set iterations and qpsolvers calls, "
           "incl. re-solves), *assembly* the "
           "Jacobians, gradient and KKT measures, *line search* the merit evaluations, *other* the rest "
           "(set-up, Hessian blocks, packing). Total is the solver's own `solve_time`.", ""]
    bt_rows = []
    for r in rows:
        if r["horizon"] == 250 and r["solver"] == "sqp" and not r.get("default_tolerance_check"):
            b = breakdown(r)
            bt_rows.append([r["label"], r["iterations"], r["qp_solves"], bc.fmt(b["total"])]
                           + [f"{bc.fmt(b[k])} ({b[k + '_share']:.0f} %)"
                              for k in ("qp", "assembly", "line_search", "other")])
    md += [bc.markdown_table(["solver", "iterations", "backend QPs", "total [ms]", "QP [ms]", "assembly [ms]",
                              "line search [ms]", "other [ms]"], bt_rows), ""]

    md += ["## Hessian: exact vs Gauss-Newton (active set, Clarabel)", "",
           "*Backend QPs*: QPs sent to Clarabel; *KKT solves*: banded solves of the active-set path.", ""]
    h_rows = []
    for N in HORIZONS:
        for hess in ("exact", "gauss-newton"):
            r = find(rows, "sqp", N, "clarabel", hess)
            h_rows.append([N, hess, r["iterations"], r["qp_solves"], r["kkt_solves"], r["hessian_fallbacks"],
                           bc.fmt(r["time_ms"]), status_text(r), bc.fmt(r["cost"], 7)])
    md += [bc.markdown_table(["N", "Hessian", "iterations", "backend QPs", "KKT solves", "GN fallbacks", "time [ms]",
                              "status", "cost"], h_rows), ""]
    if jac_rows:
        md += ["## Systems without a hand-written Hessian", "",
               "Pendulum (N=80), cart-pole (N=80 and N=60 swing-ups, N=40 recovery from 0.6 rad, 0.6 m), "
               "acrobot swing-up (N=80) and unicycle lane change under a speed limit and the lane's edge (N=60, "
               "state bounds active on many knots) of `quadrotor_lib/examples.py`, from the rollout of zero controls; "
               "the last three were added before any tuning. *auto* and *Gauss-Newton* get the "
               "Jacobians only (auto: forward differences of the Jacobians for the Lagrangian Hessian), *exact* "
               "the hand-written Hessian too (where the system has one); *ms / it.*: time per iteration; "
               "IPOPT (tol 1e-8) the CasADi copy of the dynamics. *Inertia corr.*: "
               "iterations with H + delta I; *GN fallbacks*: iterations that used Gauss-Newton instead. Median "
               f"of {data['jacobian_reps']} interleaved rounds; *per-round x IPOPT*: the quartiles of the ratio "
               "of the SQP's time to IPOPT's in the same round (how much it varies between the rounds of one run).",
               ""]
        j_body = [[r["system"], r["label"], r["iterations"], bc.fmt(r.get("iterations_over_exact")),
                   r.get("qp_solves", ""), r.get("kkt_solves", ""), r.get("inertia_corrections", ""),
                   r.get("hessian_fallbacks", ""),
                   bc.fmt(r["time_ms"]), bc.fmt(r["time_ms"] / max(r["iterations"], 1)), bc.fmt(r["time_over_ipopt"]),
                   (f"{bc.fmt(r['ratio_round_q1'])}-{bc.fmt(r['ratio_round_q3'])}" if "ratio_round_q1" in r else ""),
                   status_text(r), bc.fmt(r["cost"], 7), bc.fmt(r["max_du_ipopt"], 2)] for r in jac_rows]
        md += [bc.markdown_table(["system", "solver", "iterations", "x exact it.", "backend QPs", "KKT solves",
                                  "inertia corr.", "GN fallbacks", "time [ms]", "ms / it.", "x IPOPT",
                                  "per-round x IPOPT",
                                  "status", "cost", "max abs(u - u_IPOPT)"], j_body), ""]
    md += ["## Machine", "", bc.machine_markdown(info), "",
           f"Benchmark wall time: {wall:.1f} s. The machine is shared with other work while this runs, so "
           "absolute timings are noisy; the ratios are measured in one run.", ""]
    (out / "sqp_benchmark.md").write_text("\n".join(md))

    # ---------------------------------------------------------------- LaTeX table
    def tex_row(r):
        name = bc.tex_escape(r["label"])
        if not r["converged"]:
            name += " (failed)"
        return [name, str(r["horizon"]), bc.tex_num(r["time_ms"]), bc.tex_num(r["time_over_ipopt"]),
                str(r["iterations"]), bc.tex_num(r["cost"], 6), bc.tex_num(r["max_violation"], 2),
                bc.tex_num(r["max_du_ipopt"], 2) if r["solver"] != "ipopt" else "--"]

    tex = bc.tex_tabular(
        "lrrrrrrr",
        [["Solver", "$N$", "Time", "Time", "Iter.", "Cost", "Max.", "$\\max|u\\,-$"],
         ["", "", "[ms]", "/\\,IPOPT", "", "", "viol.", "$u_{\\mathrm{IPOPT}}|$ [N]"]],
        [[tex_row(r) for r in g] for g in groups], tabcolsep="4pt",
        comment=f"Generated by benchmarks/bench_sqp.py. Median of {reps} runs (SLSQP: 1), IPOPT build time excluded.",
    )
    (out / "sqp_benchmark.tex").write_text(tex)
    bt_tex = bc.tex_tabular(
        "lrrrrrr", [["SQP ($N=250$)", "Iter.", "Total", "QP", "Assembly", "Line search", "Other"],
                    ["QP solver, Hessian", "", "[ms]", "[ms]", "[ms]", "[ms]", "[ms]"]],
        [[[f"{backend_label(r['qp_solver'], r['active_set'])}, "
           f"{'Gauss--Newton' if r['hessian'] == 'gauss-newton' else 'exact'}",
           str(r["iterations"]), bc.tex_num(breakdown(r)["total"])]
          + [f"{bc.tex_num(breakdown(r)[k])} ({breakdown(r)[k + '_share']:.0f}\\,\\%)"
             for k in ("qp", "assembly", "line_search", "other")]
          for r in rows if r["horizon"] == 250 and r["solver"] == "sqp" and not r.get("default_tolerance_check")]],
        comment="Generated by benchmarks/bench_sqp.py. Time breakdown of the median run, in ms.", tabcolsep="4pt",
    )
    (out / "sqp_breakdown.tex").write_text(bt_tex)
    if jac_rows:
        tex_names = {v[0]: v[3] for v in JACOBIAN_VARIANTS}

        def jac_tex_row(r):
            name = "IPOPT (MUMPS)" if r["solver"] == "ipopt" else tex_names[r["variant"]]
            return [name, str(r["iterations"]), bc.tex_num(r["time_ms"]),
                    bc.tex_num(r["time_ms"] / max(r["iterations"], 1)), bc.tex_num(r["time_over_ipopt"]),
                    str(r.get("hessian_fallbacks", "--")) if r["solver"] != "ipopt" else "--",
                    bc.tex_num(r["cost"], 7) + ("" if r["converged"] else " (not converged)")]

        systems_seen = list(dict.fromkeys(r["system"] for r in jac_rows))
        groups_j = [[[f"\\multicolumn{{7}}{{l}}{{\\textit{{{bc.tex_escape(sys_name)}}}}}"]]
                    + [jac_tex_row(r) for r in jac_rows if r["system"] == sys_name] for sys_name in systems_seen]
        jac_tex = bc.tex_tabular(
            "lrrrrrr", [["Solver", "Iter.", "Time", "Per it.", "Time", "GN", "Cost"],
                        ["", "", "[ms]", "[ms]", "/\\,IPOPT", "iter.", ""]],
            groups_j, tabcolsep="4pt",
            comment=(f"Generated by benchmarks/bench_sqp.py. Median of {data['jacobian_reps']} interleaved runs; "
                     "Jacobians-only systems."),
        )
        (out / "sqp_jacobian.tex").write_text(jac_tex)

    # ---------------------------------------------------------------- macros
    b = breakdown(m250)
    gn250 = find(rows, "sqp", 250, "clarabel", "gauss-newton")
    na = "n/a"
    macros = {
        "SqpRuns": str(reps),
        "SqpTimeMs": bc.macro_value(m250["time_ms"]),
        "IpoptTimeMs": bc.macro_value(ip250["time_ms"]),
        "IpoptBuildMs": bc.macro_value(ip250["build_ms"]),
        "SqpIpoptRatio": bc.macro_value(m250["time_ms"] / ip250["time_ms"], 2),
        "SqpIterations": str(m250["iterations"]),
        "IpoptIterations": str(ip250["iterations"]),
        "SqpGNIterations": str(gn250["iterations"]),
        "SqpGNTimeMs": bc.macro_value(gn250["time_ms"]),
        "SqpCost": bc.macro_value(m250["cost"], 6),
        "IpoptCost": bc.macro_value(ip250["cost"], 6),
        "SqpMaxViolation": bc.macro_value(m250["max_violation"], 2),
        "IpoptMaxViolation": bc.macro_value(ip250["max_violation"], 2),
        "SqpIpoptMaxDu": bc.macro_value(m250["max_du_ipopt"], 2),
        "SqpQpMs": bc.macro_value(b["qp"]),
        "SqpAssemblyMs": bc.macro_value(b["assembly"]),
        "SqpLineSearchMs": bc.macro_value(b["line_search"]),
        "SqpOtherMs": bc.macro_value(b["other"]),
        "SqpQpShare": f"{b['qp_share']:.0f}",
        "SqpAssemblyShare": f"{b['assembly_share']:.0f}",
        "SqpLineSearchShare": f"{b['line_search_share']:.0f}",
        "SqpOtherShare": f"{b['other_share']:.0f}",
    }
    only = find(rows, "sqp", 250, "clarabel", "exact", active_set=False)
    macros["ClarabelOnlySqpTimeMs"] = bc.macro_value(only["time_ms"])
    macros["ClarabelOnlySqpIpoptRatio"] = bc.macro_value(only["time_ms"] / ip250["time_ms"], 2)
    macros["ClarabelOnlySqpIpoptMaxDu"] = bc.macro_value(only["max_du_ipopt"], 2)
    macros["SqpQpSolves"] = str(m250["qp_solves"])
    macros["SqpKktSolves"] = str(m250["kkt_solves"])
    for q in ("osqp", "piqp", "proxqp"):
        r = find(rows, "sqp", 250, q, "exact", active_set=False)
        cap = q.capitalize()
        macros[f"{cap}SqpTimeMs"] = bc.macro_value(r["time_ms"]) if r["converged"] else "failed"
        macros[f"{cap}SqpIterations"] = str(r["iterations"])
    for N, word in ((100, "NHundred"), (50, "NFifty")):
        m, ip = data["main"][N][0], data["ipopt"][N]
        sl = find(rows, "slsqp", N)
        macros.update({
            f"SqpTime{word}Ms": bc.macro_value(m["time_ms"]),
            f"IpoptTime{word}Ms": bc.macro_value(ip["time_ms"]),
            f"SqpIpoptRatio{word}": bc.macro_value(m["time_ms"] / ip["time_ms"], 2),
            f"SqpIterations{word}": str(m["iterations"]),
            f"IpoptIterations{word}": str(ip["iterations"]),
            f"SlsqpTime{word}Ms": bc.macro_value(sl["time_ms"]) if sl else na,
            f"SlsqpTime{word}S": bc.macro_value(sl["time_ms"] / 1e3) if sl else na,
            f"SlsqpIterations{word}": str(sl["iterations"]) if sl else na,
            f"SlsqpMaxDu{word}": bc.macro_value(sl["max_du_ipopt"], 2) if sl else na,
            f"SlsqpIpoptRatio{word}": bc.macro_value(sl["time_ms"] / ip["time_ms"]) if sl else na,
            f"SlsqpSqpRatio{word}": bc.macro_value(sl["time_ms"] / m["time_ms"]) if sl else na,
        })
    macros["SlsqpSqpRatio"] = macros["SlsqpSqpRatioNHundred"]
    for sys_name, key in JACOBIAN_MACRO_KEYS.items():
        by = {("ipopt" if r["solver"] == "ipopt" else r["variant"]): r for r in jac_rows if r["system"] == sys_name}
        for v, word in (("ipopt", "Ipopt"), *((v[0], v[4]) for v in JACOBIAN_VARIANTS)):
            r = by.get(v)
            macros[f"Jac{key}{word}Iterations"] = str(r["iterations"]) if r else na
            macros[f"Jac{key}{word}Ms"] = bc.macro_value(r["time_ms"]) if r else na
            macros[f"Jac{key}{word}MsPerIteration"] = (bc.macro_value(r["time_ms"] / r["iterations"])
                                                       if r and r["iterations"] else na)
            if v != "ipopt":
                macros[f"Jac{key}{word}Ratio"] = bc.macro_value(r["time_over_ipopt"], 3) if r else na
                macros[f"Jac{key}{word}RatioLow"] = bc.macro_value(r["ratio_round_q1"], 3) if r else na
                macros[f"Jac{key}{word}RatioHigh"] = bc.macro_value(r["ratio_round_q3"], 3) if r else na
        auto, exact = by.get("auto"), by.get("exact")
        macros[f"Jac{key}AutoTargetVerdict"] = target_verdict(auto) if auto else na
        macros[f"Jac{key}AutoKktPerIteration"] = (bc.macro_value(auto["kkt_solves"] / auto["iterations"], 2)
                                                  if auto and auto["iterations"] else na)
        macros[f"Jac{key}AutoOverExact"] = (bc.macro_value(auto["iterations"] / exact["iterations"], 3)
                                            if auto and exact else na)
    macros["JacRounds"] = str(data.get("jacobian_reps", reps))
    macros["JacTimeTarget"] = f"{TIME_TARGET:g}"
    bc.write_macros(out / "sqp_macros.tex", macros, "benchmarks/bench_sqp.py")
    return macros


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


def summary(data: dict, out: Path) -> str:
    rows = data["rows"]
    m250, ip250 = data["main"][250][0], data["ipopt"][250]
    b = breakdown(m250)
    lines = [
        "",
        "=== SQP benchmark summary ===",
        f"N=250: SQP (exact, active set, Clarabel) {m250['time_ms']:.1f} ms, {m250['iterations']} it, "
        f"cost {m250['cost']:.6f}; "
        f"IPOPT {ip250['time_ms']:.1f} ms, {ip250['iterations']} it, cost {ip250['cost']:.6f} "
        f"(build {ip250['build_ms']:.0f} ms, excluded) -> SQP/IPOPT = {m250['time_ms'] / ip250['time_ms']:.2f}; "
        f"max|u - u_IPOPT| = {m250['max_du_ipopt']:.1e}",
        f"Where the SQP time goes (N=250, {b['total']:.1f} ms): QP {b['qp_share']:.0f} %, "
        f"assembly {b['assembly_share']:.0f} %, line search {b['line_search_share']:.0f} %, "
        f"other {b['other_share']:.0f} %",
    ]
    for r in rows:
        if r["horizon"] == 250 and r["solver"] == "sqp" and r["hessian"] == "exact" and not r["active_set"]:
            lines.append(f"  backend {r['label']}: {bc.fmt(r['time_ms'])} ms, {r['iterations']} it, "
                         f"{status_text(r)}")
    gn = find(rows, "sqp", 250, "clarabel", "gauss-newton")
    lines.append(f"Hessian: exact {m250['iterations']} it / {m250['time_ms']:.1f} ms vs Gauss-Newton "
                 f"{gn['iterations']} it / {gn['time_ms']:.1f} ms")
    for N in (100, 50):
        m, ip, sl = data["main"][N][0], data["ipopt"][N], find(rows, "slsqp", N)
        line = (f"N={N}: SQP {m['time_ms']:.1f} ms, IPOPT {ip['time_ms']:.1f} ms "
                f"(SQP/IPOPT {m['time_ms'] / ip['time_ms']:.2f})")
        if sl:
            line += (f", SLSQP {sl['time_ms'] / 1e3:.2f} s ({sl['iterations']} it, {status_text(sl)}; "
                     f"SLSQP/SQP {sl['time_ms'] / m['time_ms']:.0f}, SLSQP/IPOPT {sl['time_ms'] / ip['time_ms']:.0f})")
        lines.append(line)
    for r in data.get("jacobian_rows", []):
        lines.append(f"{r['system']}: {r['label']} {r['iterations']} it, {r['time_ms']:.1f} ms "
                     f"(x IPOPT {r['time_over_ipopt']:.2f}), {status_text(r)}, cost {r['cost']:.6f}")
    lines.append(f"Results written to {out}")
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 2 repetitions, SLSQP at N=50 only, output to a temporary folder")
    ap.add_argument("--reps", type=int, default=None, help="timed repetitions for SQP and IPOPT (default 7, quick 2)")
    ap.add_argument("--output-dir", default=None, help="where to write (default benchmarks/results, quick: a temp dir)")
    args = ap.parse_args(argv)
    reps = args.reps or (2 if args.quick else 7)
    out = bc.output_directory(args.quick, args.output_dir, "bench_sqp_")
    info = bc.machine_info()
    t0 = time.perf_counter()
    data = run(reps, SLSQP_HORIZONS[-1:] if args.quick else SLSQP_HORIZONS, progress=lambda s: print(s, flush=True))
    data["jacobian_reps"] = JACOBIAN_REP_FACTOR * reps
    data["jacobian_rows"] = run_jacobian_systems(data["jacobian_reps"], args.quick,
                                                 progress=lambda s: print(s, flush=True))
    wall = time.perf_counter() - t0
    macros = write_outputs(out, data, info, wall)
    print(summary(data, out))
    return {"data": data, "macros": macros, "output_dir": out}


if __name__ == "__main__":
    main()
