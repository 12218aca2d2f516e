#!/usr/bin/env python
"""Part-1 benchmark: our sparse SQP against IPOPT and SLSQP on the looping problem.

Run from the repository root::

    python benchmarks/bench_sqp.py            # full run -> benchmarks/results/
    python benchmarks/bench_sqp.py --quick    # smoke run (2 repetitions) -> a temporary folder

Every solver starts from :func:`~quadrotor_lib.course.looping.looping_initial_guess`. Wall time
is the median of several runs after one untimed warm-up run, the runs of all SQP variants
and IPOPT at one horizon interleaved round-robin; IPOPT's NLP is built once
per horizon and its build time is excluded (reported separately). IPOPT runs at ``tol=1e-10`` and, at
N=250, also stopped by our SQP's test (``SQP_TOLERANCES``). SLSQP is run once, at
N=50 and N=100 only: the same problem with a shorter horizon (the loop starts at t=1 s and
takes 2.5 s, so N=50, i.e. 2 s, holds only part of it and N=100, 4 s, ends in the exit hover),
as a size comparison; our SQP and IPOPT are run at the same sizes so the ratios compare
equal problems. Constraint violations and costs are recomputed from each solver's
returned trajectory with our model (``problem.dynamics_defects``, bound violations).

A second part runs systems *without* a hand-written Hessian (``quadrotor_lib/examples.py``):
the pendulum swing-up, the cart-pole swing-up and a cart-pole recovery from a tilted
state, each with ``hessian="auto"`` (finite differences of the Jacobians),
``"gauss-newton"`` and ``"exact"`` (the hand-written Hessian) against IPOPT from the same
start (the rollout of zero controls), interleaved like the looping runs, and the held-out systems
(``HELD_OUT_SYSTEMS``: other starts and horizons, the default only; on the page, not in the report's table).
Then the QPs the active-set method hands on and the backend alone (``bench_sqp_fallback.py``), and a first QP
infeasible: the elastic phase (``bench_sqp_elastic.py``).
"""

from __future__ import annotations

import time
from pathlib import Path

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np
from bench_sqp_cases import (  # noqa: F401  (JACOBIAN_SYSTEMS: the systems, for other scripts)
    BACKEND_NAMES,
    BACKENDS,
    DEFAULT_TOLERANCE_CHECKS,
    HELD_OUT_SYSTEMS,
    HORIZONS,
    JACOBIAN_MACRO_KEYS,
    JACOBIAN_REP_FACTOR,
    JACOBIAN_SYSTEMS,
    JACOBIAN_VARIANTS,
    SLSQP_HORIZONS,
    SQP_TOLERANCES,
    Case,
    base_row,
    bench_slsqp,
    breakdown,
    find,
    ipm_qps,
    ipopt_row,
    median_run,
    run_interleaved,
    sqp_case,
    sqp_row,
    status_text,
)
from bench_sqp_elastic import run_elastic
from bench_sqp_fallback import run_backend_alone, run_fallback_qps
from bench_sqp_outputs import write_outputs
from reference_solvers import IpoptOCP

from quadrotor_lib.course.looping import looping_initial_guess, looping_problem
from quadrotor_lib.course.model import QuadrotorParams
from quadrotor_lib.engine import examples as systems
from quadrotor_lib.engine.solver import SQPOptions, solve_sqp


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
        matched = None
        if N == 250:  # IPOPT stopped where our SQP stops: scaled optimality 1e-6, constraint violation 1e-8
            t0 = time.perf_counter()
            nlp_matched = IpoptOCP(problem, params, tol=SQP_TOLERANCES["tol"], options=SQP_TOLERANCES["options"])
            matched_build = time.perf_counter() - t0
            matched = Case("IPOPT (our tolerances)", lambda nlp=nlp_matched, problem=problem, guess=guess: nlp.solve(
                problem.x0, problem.x_ref, problem.u_ref, *guess), reps)
        # (kind, qp_solver, qp_options, hessian, active set path, case); the backends compare with
        # every QP sent to them (SQPOptions(qp_solver=make_qp_solver(name, **settings)))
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
        run_interleaved([ipopt] + ([matched] if matched else []) + [c[-1] for c in configs], progress)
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
        if matched:
            mrow, _ = ipopt_row(problem, matched, matched_build, label="IPOPT (MUMPS), our tolerances",
                                u_ref=ires.controls)
            rows.append({**mrow, "solver": "ipopt_matched"})
        if N in slsqp_horizons:
            progress(f"N={N}: SLSQP (1 run)")
            rows.append(bench_slsqp(problem, guess, ires.controls))
    for r in rows:
        ip = ipopt_rows[r["horizon"]]
        r["time_over_ipopt"] = r["time_ms"] / ip["time_ms"]
        r["time_over_sqp"] = r["time_ms"] / main[r["horizon"]][0]["time_ms"]
    return {"rows": rows, "ipopt": ipopt_rows, "main": main, "reps": reps}


# systems without a hand-written Hessian: (name, builder, CasADi system, builder overrides)


def run_jacobian_systems(reps: int, quick: bool, progress=print, *, which=JACOBIAN_SYSTEMS,
                         variants=JACOBIAN_VARIANTS, quick_names=("pendulum swing-up", "cart-pole recovery")
                         ) -> list[dict]:
    """Rows of the Jacobians-only comparison (see the module docstring): ``which`` systems by the SQP ``variants``
    (``quick``: the systems ``quick_names`` only)."""
    rows = []
    for name, build, casadi_name, overrides, has_hessian in which:
        if quick and name not in quick_names:
            continue
        variants_here = [v for v in variants if has_hessian or v[1] != "exact"]
        problems = {v: build(jacobians_only=h != "exact", **overrides) if has_hessian else build(**overrides)
                    for v, h, *_ in variants_here}
        # IPOPT and the guess: the same system whichever variant's problem they read
        problem = problems["exact"] if "exact" in problems else next(iter(problems.values()))
        U0 = np.zeros((problem.horizon, problem.nu))
        guess = (problem.rollout(U0), U0)
        nlp = IpoptOCP(problem, systems.casadi_dynamics(casadi_name), tol=1e-8)
        ipopt = Case("IPOPT", lambda nlp=nlp, p=problem, g=guess: nlp.solve(p.x0, p.x_ref, p.u_ref, *g), reps)
        cases = {v: Case(f"SQP {v}", lambda p=problems[v], h=h, gl=gl, g=guess: solve_sqp(
            p, *g, options=SQPOptions(hessian=h, globalization=gl, max_iterations=500)), reps)
            for v, h, gl, *_ in variants_here}
        progress(f"{name}: IPOPT and SQP ({'; '.join(cases)}), {reps} interleaved rounds")
        run_interleaved([ipopt, *cases.values()], progress)
        ires, it_ms = median_run(ipopt.times, ipopt.results)
        irow = base_row("ipopt", "IPOPT (MUMPS)", problem.horizon, ipopt.times, problem, ires.states, ires.controls,
                        ires.controls)
        irow.update(system=name, hessian="exact", iterations=ires.iterations, status=ires.status,
                    converged=ires.success, time_over_ipopt=1.0)
        rows.append(irow)
        exact_iterations = None
        for (v, h, gl, *_), case in zip(variants_here, cases.values(), strict=True):
            res, t_ms = median_run(case.times, case.results)
            label = f"SQP {h} (active set, IPM, Clarabel{', merit line search' if gl == 'merit' else ''})"
            row = base_row("sqp", label, problem.horizon, case.times, problem, res.states, res.controls, ires.controls)
            tb = res.time_breakdown()
            per_round = np.asarray(case.times) / np.asarray(ipopt.times)  # the same interleaved round
            row.update(ratio_round_q1=float(np.percentile(per_round, 25)),
                       ratio_round_q3=float(np.percentile(per_round, 75)))
            row.update(system=name, qp_solver="clarabel", hessian=h, variant=v, globalization=gl,
                       iterations=res.iterations, active_set=True,
                       kkt_solves=int(sum(x.kkt_solves for x in res.history)), ipm_qps=ipm_qps(res),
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


def summary(data: dict, out: Path) -> str:
    rows = data["rows"]
    m250, ip250 = data["main"][250][0], data["ipopt"][250]
    b = breakdown(m250)
    lines = [
        "",
        "=== SQP benchmark summary ===",
        f"N=250: SQP (exact, active set, IPM, Clarabel) {m250['time_ms']:.1f} ms, {m250['iterations']} it, "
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
    args, out = bc.command_line(
        __doc__, argv, "bench_sqp", "smoke run: 2 repetitions, SLSQP at N=50 only, output to a temporary folder",
        ("--reps", {"type": int, "default": None, "help": "timed repetitions for SQP and IPOPT (default 7, quick 2)"}))
    reps = args.reps or (2 if args.quick else 7)
    info = bc.machine_info()
    t0 = time.perf_counter()
    data = run(reps, SLSQP_HORIZONS[-1:] if args.quick else SLSQP_HORIZONS, progress=lambda s: print(s, flush=True))
    data["jacobian_reps"] = JACOBIAN_REP_FACTOR * reps
    data["jacobian_rows"] = run_jacobian_systems(data["jacobian_reps"], args.quick,
                                                 progress=lambda s: print(s, flush=True))
    data["held_out_rows"] = run_jacobian_systems(data["jacobian_reps"], args.quick, which=HELD_OUT_SYSTEMS,
                                                 variants=[v for v in JACOBIAN_VARIANTS if v[0] == "auto"],
                                                 quick_names=(HELD_OUT_SYSTEMS[0][0],),
                                                 progress=lambda s: print(s, flush=True))
    data["fallback_rows"] = run_fallback_qps(reps, args.quick, progress=lambda s: print(s, flush=True))
    data["alone_rows"] = run_backend_alone(args.quick, progress=lambda s: print(s, flush=True))
    data["elastic_rows"] = run_elastic(data["jacobian_reps"], progress=lambda s: print(s, flush=True))
    wall = time.perf_counter() - t0
    macros = write_outputs(out, data, info, wall)
    print(summary(data, out))
    return {"data": data, "macros": macros, "output_dir": out}


if __name__ == "__main__":
    main()
