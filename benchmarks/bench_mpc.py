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
   round whose median step time is the median of its rounds, with each step's time the least of
   its repetitions (the spread of the rounds' medians is in the CSV).

The many-seed studies are in :mod:`bench_robustness`.
"""

from __future__ import annotations

import time
from pathlib import Path

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np
from bench_mpc_outputs import (
    OSQP_OPTIONS,
    OSQP_SOLVER_DEFAULTS,
    PROXQP_OPTIONS,
    PROXQP_SOLVER_DEFAULTS,
    ROUNDS,
    SEED,
    STEPS,
    write_closed_loop,
    write_mpc_macros,
)
from bench_sqp_cases import SQP_TOLERANCES
from reference_solvers import IpoptOCP

from quadrotor_lib.course.looping import solve_looping
from quadrotor_lib.course.metrics import loop_metrics
from quadrotor_lib.course.model import NU, NX, QuadrotorParams, hover_thrust
from quadrotor_lib.course.mpc import MPCController
from quadrotor_lib.course.simulator import Flight, simulate
from quadrotor_lib.engine.solver import SQPOptions, make_qp_solver


class IpoptNMPC:
    """Nonlinear MPC by IPOPT: the OCP of an :class:`MPCController` solved to convergence each step.

    One :class:`~reference_solvers.IpoptOCP` is built from each of ``mpc``'s problems (same horizon,
    thrust bounds, the tracking and the recovery weights), and each step solves the one ``mpc``'s weights
    schedule picks (:meth:`RecoveryMode.next <quadrotor_lib.course.mpc_settings.RecoveryMode.next>`, the same
    hysteresis); the measured state and the reference window ``mpc.reference_window(i)`` are its parameters.
    The primal guess is the previous solution shifted by one step (last knot from the reference), with the
    measured state as first knot. With ``warm_multipliers`` the multipliers are shifted the
    same way and IPOPT starts from them (``warm_start_init_point``, small ``mu_init``).
    Returns the first control clipped to the thrust bounds; an IPOPT failure is counted
    and its last iterate is still applied when finite (hover otherwise).
    """

    def __init__(self, mpc: MPCController, warm_multipliers: bool = False, **ipopt_kwargs) -> None:
        self.mpc, self.params, self.N = mpc, mpc.params, mpc.horizon
        self.warm_multipliers = warm_multipliers
        t0 = time.perf_counter()
        self.nlps = {mode: IpoptOCP(problem, mpc.params, warm_start=warm_multipliers, **ipopt_kwargs)
                     for mode, problem in mpc.core.problems.items()}
        self.build_time = time.perf_counter() - t0
        self.reset()

    def reset(self) -> None:
        self._X = self._U = None
        self.nlp, self.recovering = self.nlps["tracking"], False
        for nlp in self.nlps.values():
            nlp.lam_x = nlp.lam_g = None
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
        if self.mpc.recovery_mode is not None:  # the controller's weights schedule
            self.recovering = self.mpc.recovery_mode.next(z, x_ref[0], self.recovering)
        nlp = self.nlps["recovery" if self.recovering else "tracking"]
        if nlp is not self.nlp:  # the multipliers carry over to the other weights
            nlp.lam_x, nlp.lam_g, self.nlp = self.nlp.lam_x, self.nlp.lam_g, nlp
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
        return SQPOptions(hessian="gauss-newton", qp_solver=make_qp_solver(qp_solver, **(qp_options or {})))

    bonus = [] if bonus_plan is None else [
        {"key": "rti_bonus", "label": "RTI robust Bonus (active set, IPM, Clarabel)", "own_plan": True, "main": True,
         "ctrl": MPCController(plan=bonus_plan, min_altitude=0.0)},
        {"key": "rti_bonus_clarabel_only", "label": "RTI robust Bonus (Clarabel only)", "own_plan": True,
         "main": True, "ctrl": MPCController(plan=bonus_plan, min_altitude=0.0, mode="rti", sqp_options=only())},
    ]
    return [
        {"key": "rti_clarabel", "label": "RTI (active set, IPM, Clarabel)", "ctrl": mpc(mode="rti"), "main": True},
        {"key": "sqp_clarabel", "label": "SQP (active set, IPM, Clarabel)", "ctrl": mpc(mode="sqp"), "main": True},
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
        {"key": "ipopt_matched", "label": "IPOPT NMPC (our tolerances)",  # stopped by our SQP's test
         "ctrl": IpoptNMPC(reference, tol=SQP_TOLERANCES["tol"], options=SQP_TOLERANCES["options"]), "main": True},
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
    breakdown = None
    if isinstance(ctrl, IpoptNMPC):
        times, iters, failures = np.array(ctrl.solve_times), np.array(ctrl.iterations), int(sum(ctrl.failed))
    else:
        st = ctrl.stats
        times, iters, failures = np.array(st.solve_time), np.array(st.sqp_iterations), st.failures
        prep, feed = np.array(st.preparation_time), np.array(st.feedback_time)
        no_rows = float(np.mean(np.array(st.qp_rows) == 0))
        backend_share = float(np.mean(np.array(st.backend_solves) > 0))
        mean_kkt = float(np.mean(st.kkt_solves))
        breakdown = {**st.time_breakdown(), "mean": float(np.mean(times))}  # this round's: the parts add up
    if entry.get("own_plan"):
        reference_states = ctrl.reference_states
    m = loop_metrics(z, reference_states[: STEPS + 1])
    return {
        "key": entry["key"], "label": entry["label"], "main": entry["main"], "own_plan": bool(entry.get("own_plan")),
        **_step_times(times),
        "prep_median_ms": 1e3 * float(np.median(prep)),
        "feedback_median_ms": 1e3 * float(np.median(feed)),
        "feedback_p99_ms": 1e3 * float(np.percentile(feed, 99)),
        "equality_only_share": no_rows,
        "backend_step_share": backend_share,
        "mean_kkt_solves": mean_kkt,
        "breakdown": breakdown,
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
        "u": u, "z": z,
    }


def _step_times(times: np.ndarray) -> dict:
    """The statistics of the per-step solve times ``times`` (s)."""
    return {"median_ms": 1e3 * float(np.median(times)), "p99_ms": 1e3 * float(np.percentile(times, 99)),
            "max_ms": 1e3 * float(times.max()), "mean_ms": 1e3 * float(times.mean()),
            "steps_over_period": int((times > QuadrotorParams().dt).sum()), "times": times}


# ----------------------------------------------------------------------------- outputs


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
    """The round whose median step time is the median of the rounds, with each step's time the least of its
    repetitions over the rounds (the timeit convention: the closed loops repeat the same steps, so a burst of load
    in one round does not count; a time-budgeted SQP's steps may differ between rounds), and every round's own
    median step time."""
    chosen = dict(sorted(rounds, key=lambda r: r["median_ms"])[len(rounds) // 2])
    chosen["median_ms_rounds"] = " ".join(f"{r['median_ms']:.3f}" for r in rounds)
    chosen.update(_step_times(np.min([r["times"] for r in rounds], axis=0)), rounds=len(rounds))
    return chosen


def main(argv=None) -> dict:
    args, out = bc.command_line(__doc__, argv, "bench_mpc", "smoke run, output to a temporary folder")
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
    macros = write_mpc_macros(out, runs)
    print(summary(runs, out))
    return {"runs": runs, "macros": macros, "output_dir": out}


if __name__ == "__main__":
    main()
