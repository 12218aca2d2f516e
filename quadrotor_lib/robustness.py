"""Robustness study: the disturbed 10 s looping flown by MPC over many seeds, on a process pool."""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass

import numpy as np

from .looping import loop_metrics
from .model import NX, QuadrotorParams, check_params
from .mpc import MPCController
from .simulator import simulate

__all__ = ["RunRecord", "run_disturbed", "robustness_study", "summarize", "CLOSURE_TOL"]

CLOSURE_TOL = 0.3  # m, the loop_metrics default used for "completed"


@dataclass(frozen=True)
class RunRecord:
    """Figures of one closed-loop run (lengths in m, angles in rad, times in s)."""

    seed: int
    completed: bool
    rotation: float
    closure_error: float
    final_position_error: float
    max_tracking_error: float
    rms_tracking_error: float
    min_altitude: float
    max_solve_time: float
    median_solve_time: float
    qp_failures: int
    u_min: float
    u_max: float
    finite: bool


def run_disturbed(
    seed: int,
    duration: float = 10.0,
    disturbance: bool = True,
    params: QuadrotorParams | None = None,
    controller: MPCController | None = None,
    **controller_kwargs,
) -> tuple[RunRecord, tuple[np.ndarray, np.ndarray, np.ndarray], MPCController]:
    """One run of the course simulator from the origin under MPC; returns the record, (t, z, u), controller."""
    if controller is not None:
        p = params or controller.params
        ctrl = controller
    else:
        p = check_params(params)
        ctrl = MPCController(params=p, **controller_kwargs)
    ctrl.reset()
    steps = int(round(duration / p.dt))
    t, z, u = simulate(np.zeros(NX), ctrl, steps, disturbance=disturbance, seed=seed, params=p)
    m = loop_metrics(z, ctrl.reference_states[: steps + 1])
    s = ctrl.stats.summary()
    record = RunRecord(
        seed=int(seed),
        completed=m.completed,
        rotation=m.rotation,
        closure_error=m.closure_error,
        final_position_error=m.final_position_error,
        max_tracking_error=m.max_tracking_error,
        rms_tracking_error=m.rms_tracking_error,
        min_altitude=m.min_altitude,
        max_solve_time=s["max_solve_time"],
        median_solve_time=s["median_solve_time"],
        qp_failures=s["failures"],
        u_min=float(u.min()),
        u_max=float(u.max()),
        finite=bool(np.all(np.isfinite(z)) and np.all(np.isfinite(u))),
    )
    return record, (t, z, u), ctrl


_WORKER: dict = {}


def _init_worker(kwargs: dict) -> None:
    """Pool initializer: one controller (and one plan solve) per worker process."""
    _WORKER["ctrl"] = MPCController(**kwargs)


def _worker_run(args) -> RunRecord:
    seed, duration = args
    return run_disturbed(seed, duration, controller=_WORKER["ctrl"])[0]


def robustness_study(
    n_runs: int = 100,
    seeds: list[int] | None = None,
    duration: float = 10.0,
    processes: int | None = None,
    progress: bool = False,
    **controller_kwargs,
) -> list[RunRecord]:
    """Fly the disturbed looping for many seeds (default 0..n_runs-1) and return one record per run.

    Runs on a process pool (``processes`` workers, default: all cores, at most 2 used on
    the course machine); ``progress=True`` shows a tqdm progress bar. Extra keyword
    arguments go to :class:`MPCController` (e.g. ``min_altitude=0.0``, ``mode="sqp"``).
    """
    seeds = list(range(n_runs)) if seeds is None else [int(s) for s in seeds]
    if not seeds:
        raise ValueError("robustness_study needs at least one seed (n_runs >= 1)")
    jobs = [(s, duration) for s in seeds]
    processes = processes or min(len(seeds), os.cpu_count() or 1)
    if processes <= 1:
        ctrl = MPCController(**controller_kwargs)
        iterator = (run_disturbed(s, d, controller=ctrl)[0] for s, d in jobs)
        if progress:
            from tqdm.auto import tqdm

            iterator = tqdm(iterator, total=len(jobs), desc="robustness")
        return list(iterator)
    with ProcessPoolExecutor(max_workers=processes, initializer=_init_worker, initargs=(controller_kwargs,)) as pool:
        iterator = pool.map(_worker_run, jobs)
        if progress:
            from tqdm.auto import tqdm

            iterator = tqdm(iterator, total=len(jobs), desc="robustness")
        return list(iterator)


def summarize(records: list[RunRecord]) -> dict[str, float]:
    """Aggregate figures: completion rate, worst errors and altitudes, solve times, failures."""
    if not records:
        raise ValueError("summarize needs at least one record")
    cols = {k: np.array([asdict(r)[k] for r in records]) for k in asdict(records[0])}
    return {
        "runs": len(records),
        "completion_rate": float(cols["completed"].mean()),
        "max_closure_error": float(cols["closure_error"].max()),
        "final_within_closure_tol": float((cols["final_position_error"] <= CLOSURE_TOL).mean()),
        "max_tracking_error": float(cols["max_tracking_error"].max()),
        "mean_rms_tracking_error": float(cols["rms_tracking_error"].mean()),
        "min_altitude": float(cols["min_altitude"].min()),
        "max_solve_time": float(cols["max_solve_time"].max()),
        "median_solve_time": float(np.median(cols["median_solve_time"])),
        "qp_failures": int(cols["qp_failures"].sum()),
        "u_min": float(cols["u_min"].min()),
        "u_max": float(cols["u_max"].max()),
        "all_finite": bool(cols["finite"].all()),
    }
