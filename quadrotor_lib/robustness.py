"""Closed-loop studies: many disturbed flights of the MPC, on any ``concurrent.futures`` executor.

A study is a list of :class:`RunSpec` (seed, push scale, horizon, ...), cut into chunks
of consecutive specs; each chunk is one task that builds one controller from the plan
and flies its runs (the controller is reset before each, so a run does not depend on the
chunk it is in). The pushes of a run are drawn from ``numpy.random.default_rng(seed)``
alone, so the records are the same on the local process pool (default), on a Dask
cluster (``distributed.Client(...).get_executor()``) or inline, whatever the order in
which the tasks complete: results are collected in submission order.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace

import numpy as np

from .checks import check_positive_int, check_real
from .disturbance import PushModel
from .metrics import CLOSURE_TOL, loop_metrics
from .model import NX
from .mpc import MPCController, plan_arrays
from .simulator import Flight, WrappedAngle, fly
from .solver import SQPResult
from .tightening import altitude_backoff

__all__ = ["RunSpec", "RunRecord", "run_one", "run_study", "map_chunks", "robustness_study", "sweep", "summarize"]


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run: the looping flown from the origin for ``duration`` s.

    Attributes
    ----------
    seed : int
        Seed of the push generator of this run.
    push_scale : float
        Pushes uniform in :math:`[-s, s]` (1.0: the course); 0 or ``disturbance=False``: none.
    horizon : int
        MPC horizon :math:`N`.
    wrapped : bool
        The controller sees :math:`\\theta` wrapped to :math:`[-\\pi, \\pi)`.
    duration : float
        Flight time in s.
    disturbance : bool
        Push at all.
    forced_push : (int, (float, float, float)) or None
        ``(n, c)``: the ``n``-th push of the run (0 = the first) is ``c`` times the push bound
        instead of a random draw (e.g. a corner of the push box, ``c`` in {-1, 1}³); the other
        pushes are those of ``seed``.
    """

    seed: int
    push_scale: float = 1.0
    horizon: int = 50
    wrapped: bool = False
    duration: float = 10.0
    disturbance: bool = True
    forced_push: tuple[int, tuple[float, float, float]] | None = None


class _ForcedPushRng:
    """Draws as ``numpy.random.default_rng(seed)`` does, except that draw ``index`` is ``scale * high``."""

    def __init__(self, seed: int, index: int, scale: Sequence[float]) -> None:
        self.rng, self.index, self.scale, self.draws = np.random.default_rng(seed), int(index), np.asarray(scale), 0

    def uniform(self, low, high):
        w = self.rng.uniform(low, high)
        if self.draws == self.index:
            w = self.scale * np.asarray(high, dtype=float)
        self.draws += 1
        return w


@dataclass(frozen=True)
class RunRecord:
    """Figures of one closed-loop run (lengths in m, angles in rad, times in s).

    ``completed`` and ``settled`` are those of :func:`~quadrotor_lib.metrics.loop_metrics`.
    ``deepest_time`` is the time of the lowest point; ``deepest_push_time``,
    ``deepest_push_vy`` and ``deepest_push_attitude`` describe the last push before it (its
    time, its :math:`\\Delta v_y`, and the body angle right after it, in :math:`[0, 2\\pi)`,
    :math:`\\pi` being upside down). ``drop_after_push`` is the altitude lost from right
    after that push to the lowest point, and ``least_drop_after_push`` the least any
    controller could lose from that state: the vehicle upright at full thrust from the first
    step on, :math:`\\Delta t \\sum_l \\max(0, -v_y^+ - l\\,\\Delta t\\,(2u_{\\max}/m - g))`
    (:func:`~quadrotor_lib.tightening.altitude_backoff` with the push bound :math:`-v_y^+`),
    the physically unavoidable part. All NaN when no push came before the lowest point.
    ``recovery_steps`` counts the control steps flown in the controller's recovery mode.
    """

    seed: int
    push_scale: float
    horizon: int
    wrapped: bool
    completed: bool
    settled: bool
    rotation: float
    final_attitude_error: float
    closure_error: float
    final_position_error: float
    deepest_below_start: float
    deepest_time: float
    deepest_push_time: float
    deepest_push_vy: float
    deepest_push_attitude: float
    drop_after_push: float
    least_drop_after_push: float
    max_tracking_error: float
    rms_tracking_error: float
    min_altitude: float
    max_solve_time: float
    median_solve_time: float
    p99_solve_time: float
    qp_failures: int
    recovery_steps: int
    u_min: float
    u_max: float
    finite: bool


def run_one(controller: MPCController, spec: RunSpec) -> tuple[RunRecord, Flight]:
    """Fly ``spec`` with ``controller`` (reset first); the controller's horizon must match ``spec.horizon``."""
    if controller.horizon != spec.horizon:
        raise ValueError(f"controller horizon {controller.horizon} differs from spec.horizon {spec.horizon}")
    p = controller.params
    controller.reset()
    steps = int(round(spec.duration / p.dt))
    pushes = PushModel.course(p, spec.push_scale) if spec.disturbance else None
    law = WrappedAngle(controller) if spec.wrapped else controller
    rng = _ForcedPushRng(spec.seed, *spec.forced_push) if spec.forced_push is not None else None
    flight = fly(np.zeros(NX), law, steps, pushes=pushes, seed=spec.seed, rng=rng, params=p)
    z, u = flight.states, flight.controls
    m = loop_metrics(z, controller.reference_states[: steps + 1])
    s = controller.stats.summary()
    deepest = int(np.argmin(z[:, 2]))
    before = flight.push_steps[flight.push_steps + 1 <= deepest]
    push_t = push_vy = push_theta = drop = least_drop = float("nan")
    if before.size:
        k = int(before[-1])
        push_t, push_vy = float(flight.t[k + 1]), float(flight.pushes[k, 1])
        push_theta = float(np.mod(z[k + 1, 4], 2 * np.pi))
        drop = float(z[k + 1, 2] - z[deepest, 2])
        falling = PushModel(bound=(0.0, max(0.0, -float(z[k + 1, 3])), 0.0))
        try:
            least_drop = float(altitude_backoff(falling, p, steps)[-1])
        except ValueError:  # the thrust cannot lift this vehicle at all: it falls forever
            least_drop = float("inf")
    record = RunRecord(
        seed=int(spec.seed),
        push_scale=float(spec.push_scale),
        horizon=int(spec.horizon),
        wrapped=bool(spec.wrapped),
        completed=m.completed,
        settled=m.settled,
        rotation=m.rotation,
        final_attitude_error=m.final_attitude_error,
        closure_error=m.closure_error,
        final_position_error=m.final_position_error,
        deepest_below_start=float(z[deepest, 2] - z[0, 2]),
        deepest_time=float(flight.t[deepest]),
        deepest_push_time=push_t,
        deepest_push_vy=push_vy,
        deepest_push_attitude=push_theta,
        drop_after_push=drop,
        least_drop_after_push=least_drop,
        max_tracking_error=m.max_tracking_error,
        rms_tracking_error=m.rms_tracking_error,
        min_altitude=m.min_altitude,
        max_solve_time=s["max_solve_time"],
        median_solve_time=s["median_solve_time"],
        p99_solve_time=s["p99_solve_time"],
        qp_failures=s["failures"],
        recovery_steps=s["recovery_steps"],
        u_min=float(u.min()),
        u_max=float(u.max()),
        finite=bool(np.all(np.isfinite(z)) and np.all(np.isfinite(u))),
    )
    return record, flight


def _run_chunk(plan: tuple[np.ndarray, np.ndarray], controller_kwargs: dict, specs: tuple[RunSpec, ...]):
    """One task: one controller per horizon in the chunk, every run of the chunk in order."""
    controllers: dict[int, MPCController] = {}
    records = []
    for spec in specs:
        if spec.horizon not in controllers:
            controllers[spec.horizon] = MPCController(plan, horizon=spec.horizon, **controller_kwargs)
        records.append(run_one(controllers[spec.horizon], spec)[0])
    return records


def run_study(
    plan: SQPResult | tuple[np.ndarray, np.ndarray],
    specs: Sequence[RunSpec],
    *,
    executor: Executor | None = None,
    processes: int | None = None,
    chunk_size: int = 10,
    progress: bool = False,
    **controller_kwargs,
) -> list[RunRecord]:
    """Fly every spec and return one record per spec, in the order of ``specs``.

    Parameters
    ----------
    plan : SQPResult or (states, controls)
        The plan every controller tracks (solved once, by the caller).
    specs : sequence of RunSpec
    executor : concurrent.futures.Executor, optional
        Where the chunks run, e.g. ``distributed.Client(...).get_executor()``. Default: a
        local process pool with ``processes`` workers (all cores); ``processes=1`` runs inline.
    chunk_size : int
        Runs per task (one controller build per task).
    progress : bool
        Show a tqdm progress bar over the tasks.
    **controller_kwargs
        Passed to :class:`MPCController` (``min_altitude=0.0``, ``mode="sqp"``, ``params``, ...).
    """
    specs = list(specs)
    if not specs:
        raise ValueError("a study needs at least one run (specs is empty)")
    if not all(isinstance(s, RunSpec) for s in specs):
        raise TypeError("specs must be RunSpec objects")
    if "horizon" in controller_kwargs:
        raise TypeError("give the horizon in each RunSpec, not as a controller keyword")
    return map_chunks(_run_chunk, plan, controller_kwargs, specs, executor=executor, processes=processes,
                      chunk_size=chunk_size, progress=progress)


def map_chunks(
    task: Callable,
    plan: SQPResult | tuple[np.ndarray, np.ndarray],
    controller_kwargs: dict,
    items: Sequence,
    *,
    executor: Executor | None = None,
    processes: int | None = None,
    chunk_size: int = 10,
    progress: bool = False,
) -> list:
    """``task(plan_arrays, controller_kwargs, chunk)`` over consecutive chunks of ``items``, results in order.

    The engine of :func:`run_study`, public for studies with a task of their own (a
    module-level function returning one result per item, so that it pickles): on
    ``executor``, or a local process pool of ``processes`` workers, or inline for one.
    """
    chunk_size = check_positive_int(chunk_size, "chunk_size")
    plans = plan_arrays(plan)
    items = list(items)
    chunks = [tuple(items[k : k + chunk_size]) for k in range(0, len(items), chunk_size)]
    if executor is None and (processes or os.cpu_count() or 1) <= 1:
        results = [task(plans, controller_kwargs, c) for c in _progress(chunks, progress, len(chunks))]
        return [r for chunk in results for r in chunk]
    own = executor is None
    pool = ProcessPoolExecutor(max_workers=min(len(chunks), processes or os.cpu_count() or 1)) if own else executor
    try:
        futures = [pool.submit(task, plans, controller_kwargs, c) for c in chunks]
        for _ in _progress(as_completed(futures), progress, len(futures)):
            pass
        return [r for f in futures for r in f.result()]
    finally:
        if own:
            pool.shutdown()


def _progress(iterable: Iterable, show: bool, total: int) -> Iterable:
    if not show:
        return iterable
    from tqdm.auto import tqdm

    return tqdm(iterable, total=total, desc="closed-loop runs")


def robustness_study(
    plan: SQPResult | tuple[np.ndarray, np.ndarray],
    seeds: Iterable[int] = range(100),
    *,
    push_scale: float = 1.0,
    horizon: int = 50,
    wrapped: bool = False,
    duration: float = 10.0,
    disturbance: bool = True,
    executor: Executor | None = None,
    processes: int | None = None,
    progress: bool = False,
    **controller_kwargs,
) -> list[RunRecord]:
    """The disturbed looping flown once per seed (default seeds 0..99); see :func:`run_study`."""
    seeds = [int(s) for s in seeds]
    check_real(push_scale, "push_scale", minimum=0.0)
    base = RunSpec(0, float(push_scale), check_positive_int(horizon, "horizon"), bool(wrapped), float(duration),
                   bool(disturbance))
    specs = [replace(base, seed=s) for s in seeds]
    return run_study(plan, specs, executor=executor, processes=processes, progress=progress, **controller_kwargs)


def sweep(
    plan: SQPResult | tuple[np.ndarray, np.ndarray],
    seeds: Iterable[int] = range(100),
    *,
    push_scales: Sequence[float] = (1.0,),
    horizons: Sequence[int] = (50,),
    executor: Executor | None = None,
    processes: int | None = None,
    progress: bool = False,
    **controller_kwargs,
) -> list[RunRecord]:
    """Every combination of push scale, horizon and seed; group the records with :func:`summarize`."""
    seeds = [int(s) for s in seeds]
    specs = [
        RunSpec(s, check_real(a, "push_scales", minimum=0.0), check_positive_int(n, "horizons"))
        for a in push_scales
        for n in horizons
        for s in seeds
    ]
    return run_study(plan, specs, executor=executor, processes=processes, progress=progress, **controller_kwargs)


def summarize(records: Sequence[RunRecord]) -> dict[str, float]:
    """Aggregate figures: completion rate, worst errors and altitudes, solve times, failures, recovery mode."""
    if not records:
        raise ValueError("summarize needs at least one record")
    cols = {k: np.array([asdict(r)[k] for r in records]) for k in asdict(records[0])}
    return {
        "runs": len(records),
        "completion_rate": float(cols["completed"].mean()),
        "max_closure_error": float(cols["closure_error"].max()),
        "final_within_closure_tol": float((cols["final_position_error"] <= CLOSURE_TOL).mean()),
        "settled_rate": float(cols["settled"].mean()),
        "max_final_position_error": float(cols["final_position_error"].max()),
        "deepest_below_start": float(cols["deepest_below_start"].min()),
        "max_tracking_error": float(cols["max_tracking_error"].max()),
        "mean_rms_tracking_error": float(cols["rms_tracking_error"].mean()),
        "min_altitude": float(cols["min_altitude"].min()),
        "max_solve_time": float(cols["max_solve_time"].max()),
        "median_solve_time": float(np.median(cols["median_solve_time"])),
        "p99_solve_time": float(np.median(cols["p99_solve_time"])),
        "qp_failures": int(cols["qp_failures"].sum()),
        "runs_with_recovery": int((cols["recovery_steps"] > 0).sum()),
        "mean_recovery_steps": float(cols["recovery_steps"].mean()),
        "u_min": float(cols["u_min"].min()),
        "u_max": float(cols["u_max"].max()),
        "all_finite": bool(cols["finite"].all()),
    }

