#!/usr/bin/env python
"""Part-2 benchmark: per-step MPC solve times in the disturbed 10 s run.

Run from the repository root::

    python benchmarks/bench_mpc.py            # full run -> benchmarks/results/
    python benchmarks/bench_mpc.py --quick    # smoke run -> a temporary folder

1. One disturbed 10 s run (seed 0, ``simulate(np.zeros(6), ctrl, 250, disturbance=True,
   seed=0)``) per controller, all in the same process: our MPC in RTI mode (Clarabel, OSQP,
   PIQP, ProxQP) and SQP mode (Clarabel), and an IPOPT NMPC (:class:`IpoptNMPC`) solving the
   same OCP to convergence at every step. All track the same plan (the Part-1 optimal
   looping). Every controller is called once before its run (untimed warm-up, then reset), so
   the first step does not carry import or cache costs. Solve time is the wall time of the
   whole controller call. The run is flown ``ROUNDS`` times, round-robin over the controllers,
   so that a burst of load on the shared machine hits every controller alike; each row is the
   round whose median step time is the median of its rounds (the spread is in the CSV).

The many-seed studies are in :mod:`bench_robustness`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np
from reference_solvers import IpoptOCP

from quadrotor_lib.looping import solve_looping
from quadrotor_lib.metrics import loop_metrics
from quadrotor_lib.model import NU, NX, QuadrotorParams, hover_thrust
from quadrotor_lib.mpc import MPCController
from quadrotor_lib.simulator import Flight, simulate
from quadrotor_lib.solver import BACKEND_DEFAULT_OPTIONS, SQPOptions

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


class IpoptNMPC:
    """Nonlinear MPC by IPOPT: the OCP of an :class:`MPCController` solved to convergence each step.

    One :class:`~reference_solvers.IpoptOCP` is built from ``mpc.problem`` (same horizon,
    weights ``Q``, ``R``, ``Q_terminal``, thrust bounds); at each step the measured state and
    the reference window ``mpc.reference_window(i)`` are its parameters. The primal guess is
    the previous solution shifted by one step (last knot from the reference), with the
    measured state as first knot. With ``warm_multipliers`` the multipliers are shifted the
    same way and IPOPT starts from them (``warm_start_init_point``, small ``mu_init``).
    Returns the first control clipped to the thrust bounds; an IPOPT failure is counted
    and its last iterate is still applied when finite (hover otherwise).
    """

    def __init__(self, mpc: MPCController, warm_multipliers: bool = False, **ipopt_kwargs) -> None:
        self.mpc, self.params, self.N = mpc, mpc.params, mpc.horizon
        self.warm_multipliers = warm_multipliers
        t0 = time.perf_counter()
        self.nlp = IpoptOCP(mpc.problem, mpc.params, warm_start=warm_multipliers, **ipopt_kwargs)
        self.build_time = time.perf_counter() - t0
        self.reset()

    def reset(self) -> None:
        self._X = self._U = None
        self.nlp.lam_x = self.nlp.lam_g = None
        self.solve_times: list[float] = []
        self.iterations: list[int] = []
        self.failed: list[bool] = []
        self.statuses: list[str] = []

    def _shift_multipliers(self) -> None:
        nx, ns, N = NX, NX + NU, self.N
        lam_g = np.asarray(self.nlp.lam_g, dtype=float).ravel().reshape(N + 1, nx)
        self.nlp.lam_g = np.vstack([lam_g[1:], lam_g[-1:]]).ravel()
        lam_x = np.asarray(self.nlp.lam_x, dtype=float).ravel()
        body = lam_x[: N * ns].reshape(N, ns)
        self.nlp.lam_x = np.concatenate([np.vstack([body[1:], body[-1:]]).ravel(), lam_x[N * ns:]])

    def __call__(self, z: np.ndarray, i: int) -> np.ndarray:
        t0 = time.perf_counter()
        z = np.asarray(z, dtype=float)
        x_ref, u_ref = self.mpc.reference_window(int(i))
        if self._X is None:
            X, U = x_ref.copy(), u_ref.copy()
        else:
            X = np.vstack([self._X[1:], x_ref[-1:]])
            U = np.vstack([self._U[1:], u_ref[-1:]])
        X[0] = z
        warm = self.warm_multipliers and self.nlp.lam_g is not None
        if warm:
            self._shift_multipliers()
        res = self.nlp.solve(z, x_ref, u_ref, X, U, warm_multipliers=warm)
        finite = bool(np.all(np.isfinite(res.controls)) and np.all(np.isfinite(res.states)))
        if finite:
            self._X, self._U = res.states, res.controls
            u = res.controls[0]
        else:
            self._X, self._U = X, U
            u = U[0] if i > 0 else np.full(NU, hover_thrust(self.params))
        u = np.clip(u, self.params.u_min, self.params.u_max)
        self.solve_times.append(time.perf_counter() - t0)
        self.iterations.append(res.iterations)
        self.failed.append(not res.success)
        self.statuses.append(res.status)
        return u


# ----------------------------------------------------------------------------- closed loop
def controllers(plan, reference: MPCController, bonus_plan=None) -> list[dict]:
    """The controllers of the comparison: label, object, whether it goes in the report table/figure.

    ``bonus_plan`` adds the robust Bonus MPC (its own plan, ``min_altitude=0.0``), to compare
    its step time with the Part-2 RTI MPC's in the same run.
    """
    def mpc(**kw):
        return MPCController(plan=plan, **kw)

    def only(qp_solver="clarabel", qp_options=None):  # every QP to the backend, no active-set path
        return SQPOptions(hessian="gauss-newton", qp_solver=qp_solver, qp_options=qp_options or {},
                          active_set_iterations=0)

    bonus = [] if bonus_plan is None else [
        {"key": "rti_bonus", "label": "RTI robust Bonus (active set, Clarabel)", "own_plan": True, "main": True,
         "ctrl": MPCController(plan=bonus_plan, min_altitude=0.0)},
        {"key": "rti_bonus_clarabel_only", "label": "RTI robust Bonus (Clarabel only)", "own_plan": True,
         "main": True, "ctrl": MPCController(plan=bonus_plan, min_altitude=0.0, mode="rti", sqp_options=only())},
    ]
    return [
        {"key": "rti_clarabel", "label": "RTI (active set, Clarabel)", "ctrl": mpc(mode="rti"), "main": True},
        {"key": "sqp_clarabel", "label": "SQP (active set, Clarabel)", "ctrl": mpc(mode="sqp"), "main": True},
        {"key": "rti_clarabel_only", "label": "RTI (Clarabel only)", "ctrl": mpc(mode="rti", sqp_options=only()),
         "main": True},
        {"key": "rti_osqp", "label": "RTI (OSQP only)",
         "ctrl": mpc(mode="rti", sqp_options=only("osqp", OSQP_OPTIONS)), "main": True, "options": OSQP_OPTIONS},
        {"key": "rti_piqp", "label": "RTI (PIQP only)", "ctrl": mpc(mode="rti", sqp_options=only("piqp")),
         "main": True},
        {"key": "rti_proxqp", "label": "RTI (ProxQP only)",
         "ctrl": mpc(mode="rti", sqp_options=only("proxqp", PROXQP_OPTIONS)), "main": True,
         "options": PROXQP_OPTIONS},
        *bonus,
        {"key": "rti_osqp_default", "label": "RTI (OSQP only, default tolerances)",
         "ctrl": mpc(mode="rti", sqp_options=only("osqp", OSQP_SOLVER_DEFAULTS)), "main": False},
        {"key": "rti_proxqp_default", "label": "RTI (ProxQP only, default tolerances)",
         "ctrl": mpc(mode="rti", sqp_options=only("proxqp", PROXQP_SOLVER_DEFAULTS)), "main": False},
        {"key": "ipopt", "label": "IPOPT NMPC", "ctrl": IpoptNMPC(reference), "main": True},
        {"key": "ipopt_warm", "label": "IPOPT NMPC (warm multipliers)",
         "ctrl": IpoptNMPC(reference, warm_multipliers=True), "main": True},
    ]


def closed_loop(entry: dict, reference_states: np.ndarray) -> dict:
    ctrl = entry["ctrl"]
    ctrl(np.zeros(NX), 0)  # untimed warm-up call
    ctrl.reset()
    t0 = time.perf_counter()
    flight = Flight.from_course(*simulate(np.zeros(NX), ctrl, STEPS, disturbance=True, seed=SEED))
    z, u = flight.states, flight.controls
    wall = time.perf_counter() - t0
    prep = feed = np.full(STEPS, np.nan)  # the split is measured by our solver only
    no_rows = backend_share = mean_kkt = float("nan")
    if isinstance(ctrl, IpoptNMPC):
        times, iters, failures = np.array(ctrl.solve_times), np.array(ctrl.iterations), int(sum(ctrl.failed))
    else:
        st = ctrl.stats
        times, iters, failures = np.array(st.solve_time), np.array(st.sqp_iterations), st.failures
        prep, feed = np.array(st.preparation_time), np.array(st.feedback_time)
        no_rows = float(np.mean(np.array(st.qp_rows) == 0))
        backend_share = float(np.mean(np.array(st.backend_solves) > 0))
        mean_kkt = float(np.mean(st.kkt_solves))
    if entry.get("own_plan"):
        reference_states = ctrl.reference_states
    m = loop_metrics(z, reference_states[: STEPS + 1])
    return {
        "key": entry["key"], "label": entry["label"], "main": entry["main"], "own_plan": bool(entry.get("own_plan")),
        "median_ms": 1e3 * float(np.median(times)),
        "p99_ms": 1e3 * float(np.percentile(times, 99)),
        "max_ms": 1e3 * float(times.max()),
        "mean_ms": 1e3 * float(times.mean()),
        "prep_median_ms": 1e3 * float(np.median(prep)),
        "feedback_median_ms": 1e3 * float(np.median(feed)),
        "feedback_p99_ms": 1e3 * float(np.percentile(feed, 99)),
        "steps_over_period": int((times > QuadrotorParams().dt).sum()),
        "equality_only_share": no_rows,
        "backend_step_share": backend_share,
        "mean_kkt_solves": mean_kkt,
        "mean_iterations": float(iters.mean()),
        "failures": failures,
        "completed": m.completed,
        "settled": m.settled,
        "closure_error": m.closure_error,
        "max_tracking_error": m.max_tracking_error,
        "rms_tracking_error": m.rms_tracking_error,
        "min_altitude": m.min_altitude,
        "u_min": float(u.min()), "u_max": float(u.max()),
        "wall_s": wall,
        "times": times, "u": u, "z": z,
    }


# ----------------------------------------------------------------------------- outputs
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
        f"IPOPT NMPC: `IpoptOCP` built once (build {1e3 * plan_info['ipopt_build_s']:.0f} ms, excluded), tol 1e-10, "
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


def write_macros(out: Path, runs: list[dict]) -> dict:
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


def summary(runs: list[dict], out: Path) -> str:
    by = {r["key"]: r for r in runs}
    lines = ["", "=== MPC benchmark summary ===", f"disturbed 10 s run, seed {SEED} (median / p99 / max per-step ms, "
             "max / RMS tracking error m):"]
    for r in runs:
        lines.append(f"  {r['label']:<34} {r['median_ms']:7.2f} / {r['p99_ms']:7.2f} / {r['max_ms']:7.2f} ms  "
                     f"it {r['mean_iterations']:5.2f}  fail {r['failures']:3d}  err {r['max_tracking_error']:.3f} / "
                     f"{r['rms_tracking_error']:.3f}  {'completed' if r['completed'] else 'NOT completed'}")
    lines.append(f"RTI median / IPOPT NMPC median = {by['rti_clarabel']['median_ms'] / by['ipopt']['median_ms']:.2f} "
                 f"(vs warm-multiplier IPOPT {by['rti_clarabel']['median_ms'] / by['ipopt_warm']['median_ms']:.2f})")
    lines.append(f"Results written to {out}")
    return "\n".join(lines)


def median_round(rounds: list[dict]) -> dict:
    """The round whose median step time is the median of the rounds, with every round's median step time."""
    chosen = dict(sorted(rounds, key=lambda r: r["median_ms"])[len(rounds) // 2])
    chosen["rounds"] = len(rounds)
    chosen["median_ms_rounds"] = " ".join(f"{r['median_ms']:.3f}" for r in rounds)
    return chosen


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke run, output to a temporary folder")
    ap.add_argument("--output-dir", default=None, help="where to write (default benchmarks/results, quick: a temp dir)")
    args = ap.parse_args(argv)
    out = bc.output_directory(args.quick, args.output_dir, "bench_mpc_")
    info = bc.machine_info()
    p = QuadrotorParams()
    plan = solve_looping(p)
    entries = controllers(plan, MPCController(plan), bonus_plan=solve_looping(p, min_altitude=0.0))
    ipopt_entry = next(e for e in entries if e["key"] == "ipopt")
    plan_info = {"iterations": plan.iterations, "status": plan.status, "ipopt_build_s": ipopt_entry["ctrl"].build_time}
    reference_states = entries[0]["ctrl"].reference_states
    rounds = 1 if args.quick else ROUNDS
    flown: dict[str, list[dict]] = {e["key"]: [] for e in entries}
    for r in range(rounds):
        for e in entries:
            print(f"round {r + 1}/{rounds}, closed loop: {e['label']} ...", flush=True)
            flown[e["key"]].append(closed_loop(e, reference_states))
    runs = [median_round(flown[e["key"]]) for e in entries]
    write_closed_loop(out, runs, info, plan_info)
    macros = write_macros(out, runs)
    print(summary(runs, out))
    return {"runs": runs, "macros": macros, "output_dir": out}


if __name__ == "__main__":
    main()
