"""The outputs of ``bench_mpc.py`` (``mpc_benchmark.*``, ``mpc_solve_times.*``, ``mpc_macros.tex``), its constants."""

from __future__ import annotations

from pathlib import Path

import bench_common as bc
import numpy as np

from quadrotor_lib.model import QuadrotorParams
from quadrotor_lib.solver import BACKEND_DEFAULT_OPTIONS, SQPOptions

__all__ = ["write_closed_loop", "write_mpc_macros"]

STEPS = 250
SEED = 0
ROUNDS = 3  # interleaved repetitions of every closed-loop run (1 with --quick)
# Tolerances the first-order backends need: the SQP rejects a QP step whose equality
# residual exceeds 1e-6 (1 + |b|), which OSQP and ProxQP miss at their defaults.
OSQP_OPTIONS = BACKEND_DEFAULT_OPTIONS["osqp"]
PROXQP_OPTIONS = BACKEND_DEFAULT_OPTIONS["proxqp"]
# the backends' own defaults, passed explicitly (the library would otherwise tighten them)
OSQP_SOLVER_DEFAULTS = {"eps_abs": 1e-3, "eps_rel": 1e-3}
PROXQP_SOLVER_DEFAULTS = {"eps_abs": 1e-5}


LOOP_FIELDS = ["key", "label", "median_ms", "p99_ms", "max_ms", "mean_ms", "prep_median_ms", "feedback_median_ms",
               "feedback_p99_ms", "steps_over_period", "equality_only_share", "backend_step_share", "mean_kkt_solves",
               "mean_iterations", "failures", "completed", "settled", "closure_error", "max_tracking_error",
               "rms_tracking_error", "min_altitude",
               "u_min", "u_max", "max_du_ipopt", "median_over_ipopt", "wall_s", "rounds", "median_ms_rounds"]


# shorter names for the report's table
TEX_LABELS = {
    "rti_clarabel": "RTI (default)", "sqp_clarabel": "SQP", "rti_clarabel_only": "RTI, Clarabel only",
    "rti_osqp": "RTI, OSQP only", "rti_piqp": "RTI, PIQP only", "rti_proxqp": "RTI, ProxQP only",
    "rti_bonus": "Bonus RTI (default)", "rti_bonus_clarabel_only": "Bonus RTI, Clarabel only",
    "ipopt": "IPOPT NMPC", "ipopt_warm": "IPOPT NMPC, warm mult.",
}


def _pct(share: float) -> str:
    return "n/a" if not np.isfinite(share) else f"{100 * share:.0f} %"


def write_closed_loop(out: Path, runs: list[dict], info: dict, plan_info: dict) -> None:
    by = {r["key"]: r for r in runs}
    ip = by["ipopt"]
    for r in runs:  # against IPOPT on the same plan only
        r["max_du_ipopt"] = float("nan") if r["own_plan"] else float(np.abs(r["u"] - ip["u"]).max())
        r["median_over_ipopt"] = float("nan") if r["own_plan"] else r["median_ms"] / ip["median_ms"]
    bc.write_csv(out / "mpc_benchmark.csv", runs, LOOP_FIELDS)
    header = ["controller", "median [ms]", "p99 [ms]", "max [ms]", "preparation median [ms]",
              "feedback median / p99 [ms]", "steps > 40 ms", "median / IPOPT",
              "mean iterations", "steps calling the backend", "mean KKT solves", "failures", "loop completed",
              "settled at 10 s", "max tracking error [m]", "RMS tracking error [m]",
              "max abs(u - u_IPOPT) [N]"]
    body = [[r["label"], bc.fmt(r["median_ms"]), bc.fmt(r["p99_ms"]), bc.fmt(r["max_ms"]), bc.fmt(r["prep_median_ms"]),
             f"{bc.fmt(r['feedback_median_ms'])} / {bc.fmt(r['feedback_p99_ms'])}", r["steps_over_period"],
             bc.fmt(r["median_over_ipopt"]), bc.fmt(r["mean_iterations"]), _pct(r["backend_step_share"]),
             bc.fmt(r["mean_kkt_solves"]), r["failures"],
             "yes" if r["completed"] else "no", "yes" if r["settled"] else "no",
             bc.fmt(r["max_tracking_error"]), bc.fmt(r["rms_tracking_error"]),
             bc.fmt(r["max_du_ipopt"], 2)] for r in runs]
    md = [
        "# Part 2: MPC solve times in the disturbed 10 s run", "",
        f"Seed {SEED}, {STEPS} steps of 40 ms, horizon N=50, all controllers tracking the Part-1 optimal plan, run "
        "one after the other in the same process. Solve time = wall time of the controller call (warm start, "
        "solve, bookkeeping); each controller is called once before its run (untimed). *Iterations*: SQP "
        "iterations (QPs) for our MPC, IPOPT iterations for the NMPC. *Failures*: steps where our QP failed "
        "(fallback applied) or IPOPT did not report success. Tracking error: position distance to "
        "`ctrl.reference_states[:251]`. max abs(u - u_IPOPT): applied thrusts against the IPOPT NMPC run "
        "(same pushes). *Preparation*: linearization and QP assembly; *feedback*: the QP solves (the acados "
        "split; measured inside our solver, so not for IPOPT).", "",
        bc.markdown_table(header, body), "",
        "*Active set, Clarabel* (the library's default): each QP is first solved by primal-dual active-set "
        "iterations on the banded KKT system from the shifted working set (`quadrotor_lib.solver.active_set`), "
        "and goes to Clarabel (through qpsolvers) only when its active set does not settle within "
        f"`SQPOptions.active_set_iterations` = {SQPOptions().active_set_iterations} iterations; *steps calling the "
        "backend* counts the steps where that happened, *mean KKT solves* the banded solves per step. *... only*: "
        "every QP sent to that backend (`active_set_iterations=0`), which is how the backends compare.", "",
        "*RTI robust Bonus*: the Bonus plan (`solve_looping(min_altitude=0.0)`) tracked by "
        "`MPCController(plan, min_altitude=0.0)` (the tightened soft altitude bound) under the same pushes; its "
        "tracking error is to its own plan, and it is not compared with the IPOPT run (another plan). Its median "
        "step over the Part-2 RTI's in this run: "
        f"**{by['rti_bonus']['median_ms'] / by['rti_clarabel']['median_ms']:.3g}** (Clarabel only: "
        f"{by['rti_bonus_clarabel_only']['median_ms'] / by['rti_clarabel_only']['median_ms']:.3g}); "
        f"lowest altitude {by['rti_bonus']['min_altitude']:.2e} m. Steps whose last QP had no bound row at its "
        f"bound: {100 * by['rti_bonus']['equality_only_share']:.0f} % (Bonus) against "
        f"{100 * by['rti_clarabel']['equality_only_share']:.0f} % (Part-2 RTI).", "",
        f"Backend options: OSQP `{OSQP_OPTIONS}`, ProxQP `{PROXQP_OPTIONS}` (Gauss-Newton Hessian, like the default "
        "MPC; the library's defaults for these backends). The rows *default tolerances* pass the backends' own "
        f"defaults explicitly (OSQP `{OSQP_SOLVER_DEFAULTS}`, ProxQP `{PROXQP_SOLVER_DEFAULTS}`): our SQP rejects "
        "steps whose equality residual exceeds 1e-6 (1 + |b|), and the controller falls back to the shifted "
        "previous plan on those steps.", "",
        f"IPOPT NMPC: one `IpoptOCP` per weight set of the RTI controller (tracking, recovery), the same weights "
        f"schedule, built once (build {1e3 * plan_info['ipopt_build_s']:.0f} ms, excluded), tol 1e-10, "
        "MUMPS, primal warm start from the shifted previous solution; the *warm multipliers* variant also shifts "
        "the multipliers and sets IPOPT's warm_start_init_point (mu_init 1e-4).", "",
        "Ratio RTI (active set, Clarabel) median / IPOPT NMPC median: "
        f"**{by['rti_clarabel']['median_over_ipopt']:.3g}** "
        f"(against the warm-multiplier IPOPT: "
        f"{by['rti_clarabel']['median_ms'] / by['ipopt_warm']['median_ms']:.3g}).", "",
        f"Plan: Part-1 SQP, {plan_info['iterations']} iterations, {plan_info['status']}.", "",
        f"Each run was flown {runs[0]['rounds']} times, round-robin over the controllers; every row is the round whose "
        "median step time is the median of its rounds (all rounds' medians: column `median_ms_rounds` of the CSV).",
        "",
        "Per-step times: `mpc_solve_times.csv` (ms), figure `mpc_solve_times.pdf`/`.png`.", "",
        "## Machine", "", bc.machine_markdown(info), "",
        "The machine is shared with other work while this runs, so the timings are noisy (the p99 and max "
        "especially); the ratios are measured in one run.", "",
    ]
    (out / "mpc_benchmark.md").write_text("\n".join(md))
    tex_rows = [[bc.tex_escape(TEX_LABELS.get(r["key"], r["label"])), bc.tex_num(r["median_ms"]),
                 bc.tex_num(r["p99_ms"]), bc.tex_num(r["max_ms"]), str(r["steps_over_period"]),
                 bc.tex_num(r["median_over_ipopt"]), bc.tex_num(r["mean_iterations"]),
                 "--" if not np.isfinite(r["backend_step_share"]) else f"{100 * r['backend_step_share']:.0f}",
                 str(r["failures"]), bc.tex_num(r["max_tracking_error"]),
                 bc.tex_num(r["rms_tracking_error"]), bc.tex_num(r["max_du_ipopt"], 2)]
                for r in runs if r["main"]]
    tex = bc.tex_tabular(
        "lrrrrrrrrrrr",
        [["", "\\multicolumn{5}{c}{Solve time per step}", "", "", "", "\\multicolumn{2}{c}{Position error}", ""],
         ["\\cmidrule(lr){2-6}\\cmidrule(lr){10-11} Controller", "Median", "p99", "Max", "$>$\\,40\\,ms",
          "/\\,IPOPT", "Iter.", "Backend", "Fail.", "Max", "RMS", "$\\max|u - u_{\\mathrm{IPOPT}}|$"],
         ["", "[ms]", "[ms]", "[ms]", "steps", "median", "", "[\\%]", "", "[m]", "[m]", "[N]"]],
        [tex_rows[:-4], tex_rows[-4:-2], tex_rows[-2:]], tabcolsep="3pt",
        comment="Generated by benchmarks/bench_mpc.py. Per-step solve times, disturbed 10 s run, seed 0.",
    )
    (out / "mpc_benchmark.tex").write_text(tex)

    # per-step series and figure
    cols = {"step": np.arange(STEPS)}
    cols.update({f"{r['key']}_ms": 1e3 * r["times"] for r in runs})
    rows = [{k: (int(v[i]) if k == "step" else f"{v[i]:.4f}") for k, v in cols.items()} for i in range(STEPS)]
    bc.write_csv(out / "mpc_solve_times.csv", rows, list(cols))
    # the figure shows the four that matter (the table has all of them)
    plotted = ("rti_clarabel", "sqp_clarabel", "rti_clarabel_only", "rti_bonus", "ipopt")
    series = {r["label"]: r["times"] for r in runs if r["key"] in plotted}
    plot_times(series, out)


def plot_times(series: dict, out: Path) -> None:
    import matplotlib

    from quadrotor_lib.viz import plot_solve_times, save_figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plot_solve_times(series, period=QuadrotorParams().dt, figsize=(7.0, 3.6))
    # plot_solve_times makes head room for an in-axes legend; with this many series it would
    # take half the axes, so the legend goes below the axes and the limits follow the data
    ax = fig.axes[0]
    values = np.concatenate([1e3 * np.asarray(t) for t in series.values()] + [[1e3 * QuadrotorParams().dt]])
    values = values[np.isfinite(values) & (values > 0)]
    ax.set_ylim(values.min() / 1.5, values.max() * 1.5)
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False)
    save_figure(fig, "mpc_solve_times", out)
    plt.close(fig)


def write_mpc_macros(out: Path, runs: list[dict]) -> dict:
    by = {r["key"]: r for r in runs}
    macros = {"ControlPeriodMs": bc.fmt(1e3 * QuadrotorParams().dt)}
    for key, prefix in (("rti_clarabel", "Rti"), ("sqp_clarabel", "SqpMpc"), ("ipopt", "IpoptMpc"),
                        ("ipopt_warm", "IpoptMpcWarm"), ("rti_osqp", "OsqpRti"), ("rti_piqp", "PiqpRti"),
                        ("rti_proxqp", "ProxqpRti"), ("rti_bonus", "BonusRti"),
                        ("rti_clarabel_only", "RtiClarabelOnly"), ("rti_bonus_clarabel_only", "BonusRtiClarabelOnly")):
        r = by[key]
        macros.update({
            f"{prefix}MedianMs": bc.macro_value(r["median_ms"]),
            f"{prefix}PNinetyNineMs": bc.macro_value(r["p99_ms"]),
            f"{prefix}MaxMs": bc.macro_value(r["max_ms"]),
            f"{prefix}StepsOverPeriod": str(r["steps_over_period"]),
            f"{prefix}MeanIterations": bc.macro_value(r["mean_iterations"]),
            f"{prefix}Failures": str(r["failures"]),
            f"{prefix}MaxTrackingError": bc.macro_value(r["max_tracking_error"]),
            f"{prefix}RmsTrackingError": bc.macro_value(r["rms_tracking_error"]),
        })
        if np.isfinite(r["prep_median_ms"]):
            macros[f"{prefix}PrepMedianMs"] = bc.macro_value(r["prep_median_ms"])
            macros[f"{prefix}FeedbackMedianMs"] = bc.macro_value(r["feedback_median_ms"])
            macros[f"{prefix}FeedbackPNinetyNineMs"] = bc.macro_value(r["feedback_p99_ms"])
    for key, prefix in (("rti_osqp_default", "OsqpDefault"), ("rti_proxqp_default", "ProxqpDefault")):
        r = by[key]
        macros[f"{prefix}Failures"] = str(r["failures"])
        macros[f"{prefix}Steps"] = str(STEPS)
        macros[f"{prefix}MaxTrackingError"] = bc.macro_value(r["max_tracking_error"])
        macros[f"{prefix}Completed"] = "yes" if r["completed"] else "no"
    macros["BonusRtiEqualityOnlyPct"] = f"{100 * by['rti_bonus']['equality_only_share']:.0f}"
    macros["RtiEqualityOnlyPct"] = f"{100 * by['rti_clarabel']['equality_only_share']:.0f}"
    macros["BonusRtiOverRti"] = bc.macro_value(by["rti_bonus"]["median_ms"] / by["rti_clarabel"]["median_ms"], 2)
    macros["BonusRtiOverRtiClarabelOnly"] = bc.macro_value(
        by["rti_bonus_clarabel_only"]["median_ms"] / by["rti_clarabel_only"]["median_ms"], 2)
    for key, prefix in (("rti_clarabel", "Rti"), ("rti_bonus", "BonusRti"), ("sqp_clarabel", "SqpMpc")):
        macros[f"{prefix}BackendStepPct"] = f"{100 * by[key]['backend_step_share']:.0f}"
        macros[f"{prefix}MeanKktSolves"] = bc.macro_value(by[key]["mean_kkt_solves"], 2)
    macros["ActiveSetIterations"] = str(SQPOptions().active_set_iterations)
    macros["RtiIpoptRatio"] = bc.macro_value(by["rti_clarabel"]["median_ms"] / by["ipopt"]["median_ms"], 2)
    macros["RtiIpoptWarmRatio"] = bc.macro_value(by["rti_clarabel"]["median_ms"] / by["ipopt_warm"]["median_ms"], 2)
    macros["RtiIpoptMaxDu"] = bc.macro_value(by["rti_clarabel"]["max_du_ipopt"], 2)
    macros["SqpMpcIpoptMaxDu"] = bc.macro_value(by["sqp_clarabel"]["max_du_ipopt"], 2)
    bc.write_macros(out / "mpc_macros.tex", macros, "benchmarks/bench_mpc.py")
    return macros
