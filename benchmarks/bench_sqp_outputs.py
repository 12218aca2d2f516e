"""The outputs of ``bench_sqp.py``: ``sqp_benchmark.{csv,md,tex}``, ``sqp_breakdown.tex``, ``sqp_jacobian.tex``
and ``sqp_macros.tex`` in the results folder."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import bench_common as bc
from bench_sqp_cases import (
    BACKENDS,
    CSV_FIELDS,
    HORIZONS,
    JACOBIAN_MACRO_KEYS,
    JACOBIAN_VARIANTS,
    SQP_TOLERANCES,
    TIME_TARGET,
    breakdown,
    find,
    main_table_rows,
    status_text,
    target_verdict,
)
from bench_sqp_elastic import elastic_macros, elastic_markdown
from bench_sqp_fallback import fallback_macros, fallback_markdown
from bench_sqp_tables import BREAKDOWN_TABLE, JACOBIAN_TABLE, SOLVER_TABLE
from reference_solvers import IPOPT_TOL

__all__ = ["write_outputs"]


def write_outputs(out: Path, data: dict, info: dict, wall: float) -> dict[str, str]:
    """Write every output of a run to ``out``; returns the report's macros."""
    rows, jac_rows = data["rows"], data.get("jacobian_rows", [])
    bc.write_csv(out / "sqp_benchmark.csv", [{"system": "looping", **r} for r in rows] + jac_rows
                 + data.get("held_out_rows", []), CSV_FIELDS)
    write_markdown(out, data, info, wall)
    write_tex(out, data)
    return write_macros(out, data, info)


def _context(data: dict):
    rows, reps = data["rows"], data["reps"]
    return rows, reps, data.get("jacobian_rows", []), main_table_rows(rows)


def write_markdown(out: Path, data: dict, info: dict, wall: float) -> None:
    """``sqp_benchmark.md``."""
    rows, reps, jac_rows, groups = _context(data)
    md = ["# Part 1: SQP benchmark on the looping problem", ""]
    md += [
        f"Median wall time of {reps} runs (after one untimed warm-up run; the runs of all SQP variants and IPOPT "
        "at one N interleaved round-robin, so load bursts from other work hit all alike) for SQP and IPOPT, "
        "one run for SLSQP, "
        "all from `looping_initial_guess`. IPOPT: CasADi SX NLP with MUMPS, built once per horizon; the build "
        "time is **excluded** from its time (column *build*). SLSQP is run at N=50 and N=100 only: the same "
        "problem at a shorter horizon (N=50 is 2 s, the loop starts at 1 s and lasts 2.5 s, so it does not fit; "
        "N=100, 4 s, ends in the exit hover): a size comparison, not the looping itself. Cost, violation "
        "(largest Euler defect or bound violation, recomputed with our model) and max |u - u_IPOPT| "
        "(IPOPT at the same N) are those of the returned trajectory.",
        "",
        "## Solvers",
        "",
    ]
    md += [SOLVER_TABLE.markdown(r for g in groups for r in g), ""]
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
    md += [BREAKDOWN_TABLE.markdown(_breakdown_rows(rows)), ""]

    md += _hessian_markdown(rows) + _jacobian_markdown(data, jac_rows) + _held_out_markdown(data)
    if data.get("fallback_rows") or data.get("alone_rows"):
        md += fallback_markdown(data.get("fallback_rows", []), data["reps"], data.get("alone_rows"))
    if data.get("elastic_rows"):
        md += elastic_markdown(data["elastic_rows"], data["jacobian_reps"])
    md += ["## Machine", "", bc.machine_markdown(info), "",
           f"Benchmark wall time: {wall:.1f} s. The machine is shared with other work while this runs, so "
           "absolute timings are noisy; the ratios are measured in one run.", ""]
    (out / "sqp_benchmark.md").write_text("\n".join(md))


def _hessian_markdown(rows: list[dict]) -> list[str]:
    """The section comparing the exact and the Gauss-Newton Hessian."""
    md = []
    md += ["## Hessian: exact vs Gauss-Newton (active set, IPM, Clarabel)", "",
           "*Backend QPs*: QPs sent to Clarabel; *KKT solves*: Riccati factorizations of the active-set and "
           "interior-point (IPM) methods.", ""]
    h_rows = []
    for N in HORIZONS:
        for hess in ("exact", "gauss-newton"):
            r = find(rows, "sqp", N, "clarabel", hess)
            h_rows.append([N, hess, r["iterations"], r["qp_solves"], r["kkt_solves"], r["hessian_fallbacks"],
                           bc.fmt(r["time_ms"]), status_text(r), bc.fmt(r["cost"], 7)])
    md += [bc.markdown_table(["N", "Hessian", "iterations", "backend QPs", "KKT solves", "fallbacks", "time [ms]",
                              "status", "cost"], h_rows), ""]
    return md


def _jacobian_markdown(data: dict, jac_rows: list[dict]) -> list[str]:
    """The section of the systems without a hand-written Hessian (none without rows)."""
    md = []
    if jac_rows:
        md += ["## Systems without a hand-written Hessian", "",
               "Pendulum (N=80), cart-pole (N=80 and N=60 swing-ups, N=40 recovery from 0.6 rad, 0.6 m), "
               "acrobot swing-up (N=80) and unicycle lane change under a speed limit and the lane's edge (N=60, "
               "state bounds active on many knots) of `quadrotor_lib/examples.py` and `examples_jacobians.py`, "
               "from the rollout of zero controls; "
               "the last three were added before any tuning. *auto* and *Gauss-Newton* get the "
               "Jacobians only (auto: forward differences of the Jacobians for the Lagrangian Hessian), *exact* "
               "the hand-written Hessian too (where the system has one); *ms / it.*: time per iteration; "
               "IPOPT (tol 1e-8) the CasADi copy of the dynamics. *Inertia corr.*: "
               "iterations with H + delta I; *fallbacks*: iterations that used a convex fallback instead "
               "(Gauss-Newton, or after a full step Gauss-Newton plus the positive part of the dynamics' "
               "curvature). Median "
               f"of {data['jacobian_reps']} interleaved rounds; *per-round x IPOPT*: the quartiles of the ratio "
               "of the SQP's time to IPOPT's in the same round (how much it varies between the rounds of one run).",
               ""]
        md += [JACOBIAN_TABLE.markdown(jac_rows), ""]
    return md


def _held_out(data: dict) -> tuple[list[dict], list[tuple[dict, float]], list[dict]]:
    """The held-out systems' SQP rows; those at another optimum than IPOPT's (both converged, costs apart by more
    than 1e-6 (1 + IPOPT's cost)) with IPOPT's cost; the others."""
    held = data.get("held_out_rows", [])
    ipopt = {r["system"]: r for r in held if r["solver"] == "ipopt"}
    sqp = [r for r in held if r["solver"] == "sqp"]
    other = [(r, ip["cost"]) for r in sqp if r["converged"] and (ip := ipopt[r["system"]])["converged"]
             and abs(r["cost"] - ip["cost"]) > 1e-6 * (1.0 + abs(ip["cost"]))]
    apart = {r["system"] for r, _ in other}
    return sqp, other, [r for r in sqp if r["system"] not in apart]


def _over_target(rows: list[dict]) -> list[str]:
    """The systems of ``rows`` whose median time ratio to IPOPT exceeds the target."""
    return [r["system"] for r in rows if r["time_over_ipopt"] > TIME_TARGET]


def _held_out_markdown(data: dict) -> list[str]:
    """The section of the held-out Jacobians-only systems (none without rows)."""
    sqp, other, same = _held_out(data)
    if not sqp:
        return []
    over, same_over = _over_target(sqp), _over_target(same)
    at_other = "; ".join(f"{r['system']} ({bc.fmt(r['cost'], 7)} against IPOPT's {bc.fmt(c, 7)})" for r, c in other)
    return ["## Held-out systems (the Jacobians-only target's generality)", "",
            "Other starts and horizons of the systems above, chosen before any change of the session that added "
            "them and never tuned on; the library default (*SQP auto*) against IPOPT as above, "
            f"{data['jacobian_reps']} interleaved rounds. Not in the report's table. Median ratio above "
            f"{TIME_TARGET:g} x IPOPT: {len(over)} of {len(sqp)}" + (f" ({'; '.join(over)})" if over else "")
            + ". At another local optimum than IPOPT's (both converged, costs apart by more than 1e-6 (1 + |IPOPT's "
            "cost|); the time ratio then compares two different solves): " + (at_other or "none")
            + f". At IPOPT's optimum: {len(same_over)} of {len(same)} above {TIME_TARGET:g} x IPOPT"
            + (f" ({'; '.join(same_over)})" if same_over else "") + ".", "",
            JACOBIAN_TABLE.markdown(data["held_out_rows"]), ""]


def _held_out_macros(data: dict, na: str) -> dict[str, str]:
    """The held-out systems: how many, how many end at another optimum than IPOPT's (and at a lower cost), how
    many of the others exceed the target and their largest ratio."""
    sqp, other, same = _held_out(data)
    ratios = [r["time_over_ipopt"] for r in same]
    return {"HeldOutCount": str(len(sqp)), "HeldOutOtherOptimum": str(len(other)),
            "HeldOutOtherLower": str(sum(r["cost"] < c for r, c in other)),
            "HeldOutSameOptimum": str(len(same)),
            "HeldOutSameOptimumOver": str(len(_over_target(same))),
            "HeldOutSameOptimumWorst": bc.macro_value(max(ratios)) if ratios else na}


def write_tex(out: Path, data: dict) -> None:
    """``sqp_benchmark.tex``, ``sqp_breakdown.tex`` and ``sqp_jacobian.tex``."""
    rows, reps, jac_rows, groups = _context(data)
    tex = replace(SOLVER_TABLE, comment=f"Generated by benchmarks/bench_sqp.py. Median of {reps} runs (SLSQP: 1), "
                                         "IPOPT build time excluded.").tabular(groups)
    (out / "sqp_benchmark.tex").write_text(tex)
    (out / "sqp_breakdown.tex").write_text(BREAKDOWN_TABLE.tabular([_breakdown_rows(rows)]))
    if jac_rows:
        systems_seen = list(dict.fromkeys(r["system"] for r in jac_rows))
        groups_j = [[[f"\\multicolumn{{7}}{{l}}{{\\textit{{{bc.tex_escape(sys_name)}}}}}"]]
                    + [r for r in jac_rows if r["system"] == sys_name] for sys_name in systems_seen]
        comment = (f"Generated by benchmarks/bench_sqp.py. Median of {data['jacobian_reps']} interleaved runs; "
                   "Jacobians-only systems.")
        (out / "sqp_jacobian.tex").write_text(replace(JACOBIAN_TABLE, comment=comment).tabular(groups_j))


def _breakdown_rows(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["horizon"] == 250 and r["solver"] == "sqp" and not r.get("default_tolerance_check")]


def _auto_ratio_range(jac_rows: list[dict], na: str) -> dict[str, str]:
    """The smallest and largest time ratio to IPOPT of the ``auto`` rows."""
    ratios = [r["time_over_ipopt"] for r in jac_rows if r["solver"] != "ipopt" and r["variant"] == "auto"]
    return {"JacAutoRatioMin": bc.macro_value(min(ratios), 3) if ratios else na,
            "JacAutoRatioMax": bc.macro_value(max(ratios), 3) if ratios else na}


def _horizon_macros(data: dict, rows: list[dict], na: str) -> dict[str, str]:
    """SQP, IPOPT and SLSQP at N = 100 and N = 50."""
    macros = {}
    for N, word in ((100, "NHundred"), (50, "NFifty")):
        m, ip = data["main"][N][0], data["ipopt"][N]
        sl = find(rows, "slsqp", N)
        macros.update({
            f"SqpTime{word}Ms": bc.macro_value(m["time_ms"]),
            f"IpoptTime{word}Ms": bc.macro_value(ip["time_ms"]),
            f"SqpIpoptRatio{word}": bc.macro_value(m["time_ms"] / ip["time_ms"]),
            f"SqpIterations{word}": str(m["iterations"]),
            f"IpoptIterations{word}": str(ip["iterations"]),
            f"SlsqpTime{word}Ms": bc.macro_value(sl["time_ms"]) if sl else na,
            f"SlsqpTime{word}S": bc.macro_value(sl["time_ms"] / 1e3) if sl else na,
            f"SlsqpIterations{word}": str(sl["iterations"]) if sl else na,
            f"SlsqpMaxDu{word}": bc.macro_value(sl["max_du_ipopt"], 2) if sl else na,
            f"SlsqpIpoptRatio{word}": bc.macro_value(sl["time_ms"] / ip["time_ms"]) if sl else na,
            f"SlsqpSqpRatio{word}": bc.macro_value(sl["time_ms"] / m["time_ms"]) if sl else na,
        })
    return macros


def _jacobian_macros(jac_rows: list[dict], na: str) -> dict[str, str]:
    """Per Jacobians-only system and variant: iterations, times and ratios to IPOPT."""
    macros = {}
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
    return macros


def write_macros(out: Path, data: dict, info: dict) -> dict[str, str]:
    """``sqp_macros.tex`` (with the machine's, :func:`bench_common.machine_macros`); returns the macros."""
    rows, reps, jac_rows, groups = _context(data)
    m250, ip250 = data["main"][250][0], data["ipopt"][250]
    b = breakdown(m250)
    gn250 = find(rows, "sqp", 250, "clarabel", "gauss-newton")
    na = "n/a"
    macros = {
        "SqpRuns": str(reps),
        "SqpTimeMs": bc.macro_value(m250["time_ms"]),
        "IpoptTimeMs": bc.macro_value(ip250["time_ms"]),
        "IpoptBuildMs": bc.macro_value(ip250["build_ms"]),
        "SqpIpoptRatio": bc.macro_value(m250["time_ms"] / ip250["time_ms"]),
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
    macros["IpoptTolExponent"] = f"{math.log10(IPOPT_TOL):.0f}"  # a setting, printed as a power of ten
    matched = next(r for r in rows if r["solver"] == "ipopt_matched")  # IPOPT stopped by our SQP's test
    macros |= {"IpoptMatchedTimeMs": bc.macro_value(matched["time_ms"]),
               "IpoptMatchedIterations": str(matched["iterations"]),
               "SqpIpoptMatchedRatio": bc.macro_value(m250["time_ms"] / matched["time_ms"], 2),
               "IpoptMatchedMaxDu": bc.macro_value(matched["max_du_ipopt"], 2),
               "IpoptMatchedTol": f"{SQP_TOLERANCES['tol']:.0e}",
               "IpoptMatchedConstrViolTol": f"{SQP_TOLERANCES['options']['constr_viol_tol']:.0e}"}
    only = find(rows, "sqp", 250, "clarabel", "exact", active_set=False)
    macros["ClarabelOnlySqpTimeMs"] = bc.macro_value(only["time_ms"])
    macros["ClarabelOnlySqpIpoptRatio"] = bc.macro_value(only["time_ms"] / ip250["time_ms"])
    macros["ClarabelOnlySqpIpoptMaxDu"] = bc.macro_value(only["max_du_ipopt"], 2)
    macros["SqpQpSolves"] = str(m250["qp_solves"])
    macros["SqpKktSolves"] = str(m250["kkt_solves"])
    for q in ("osqp", "piqp", "proxqp"):
        r = find(rows, "sqp", 250, q, "exact", active_set=False)
        cap = q.capitalize()
        macros[f"{cap}SqpTimeMs"] = bc.macro_value(r["time_ms"]) if r["converged"] else "failed"
        macros[f"{cap}SqpIterations"] = str(r["iterations"])
    macros.update(_horizon_macros(data, rows, na))
    macros["SlsqpSqpRatio"] = macros["SlsqpSqpRatioNHundred"]
    macros.update(_jacobian_macros(jac_rows, na))
    macros.update(_auto_ratio_range(jac_rows, na))
    macros.update(_held_out_macros(data, na))
    macros.update(fallback_macros(data.get("fallback_rows", []), data.get("alone_rows")))
    macros.update(elastic_macros(data.get("elastic_rows", [])))
    macros["JacRounds"] = str(data.get("jacobian_reps", reps))
    macros["JacTimeTarget"] = f"{TIME_TARGET:g}"
    macros.update(bc.machine_macros(info))
    bc.write_macros(out / "sqp_macros.tex", macros, "benchmarks/bench_sqp.py")
    return macros
