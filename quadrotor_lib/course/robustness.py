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

from collections.abc import Iterable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from ..engine.checks import check_positive_int, check_real
from ..engine.parallel import map_chunks
from ..engine.solver import SQPResult
from ..engine.solver.qp import random_qp_failures
from .disturbance import ForcedPushRng, PushModel
from .metrics import CLOSURE_TOL, LoopMetrics, PushExcursion, loop_metrics, push_excursion
from .model import NX
from .mpc import MPCController
from .plan import Plan
from .simulator import Flight, WrappedAngle, fly

FAULT_SEED_OFFSET = 10_000  # the fault stream of run ``seed`` is seeded FAULT_SEED_OFFSET + seed

__all__ = ["RunSpec", "RunRecord", "run_one", "run_study", "robustness_study", "sweep", "summarize"]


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
    push_phase : int
        Step after which the first push comes (then one every second; 0: the course's schedule).
    qp_failure_rate : float
        Share of the QP solves that fail (:func:`~quadrotor_lib.engine.solver.qp.faults.random_qp_failures`,
        seeded ``FAULT_SEED_OFFSET + seed``); 0: none.
    """

    seed: int
    push_scale: float = 1.0
    horizon: int = 50
    wrapped: bool = False
    duration: float = 10.0
    disturbance: bool = True
    forced_push: tuple[int, tuple[float, float, float]] | None = None
    push_phase: int = 0
    qp_failure_rate: float = 0.0


# the flat record (CSV columns, in order): name -> (part, field of that part)
_FLAT = (
    ("seed", "spec", "seed"), ("push_scale", "spec", "push_scale"), ("horizon", "spec", "horizon"),
    ("wrapped", "spec", "wrapped"), ("push_phase", "spec", "push_phase"), ("completed", "loop", "completed"),
    ("settled", "loop", "settled"),
    ("rotation", "loop", "rotation"), ("final_attitude_error", "loop", "final_attitude_error"),
    ("closure_error", "loop", "closure_error"), ("final_position_error", "loop", "final_position_error"),
    ("deepest_below_start", "excursion", "deepest_below_start"), ("deepest_time", "excursion", "deepest_time"),
    ("deepest_push_time", "excursion", "push_time"), ("deepest_push_vy", "excursion", "push_vy"),
    ("deepest_push_attitude", "excursion", "push_attitude"), ("drop_after_push", "excursion", "drop"),
    ("least_drop_after_push", "excursion", "least_drop"), ("max_tracking_error", "loop", "max_tracking_error"),
    ("rms_tracking_error", "loop", "rms_tracking_error"), ("min_altitude", "loop", "min_altitude"),
    ("max_solve_time", "stats", "max_solve_time"), ("median_solve_time", "stats", "median_solve_time"),
    ("p99_solve_time", "stats", "p99_solve_time"), ("qp_failures", "stats", "failures"),
    ("recovery_steps", "stats", "recovery_steps"), ("max_bound_multiplier", "stats", "max_bound_multiplier"),
    ("steps", "stats", "steps"), ("backend_steps", "stats", "backend_steps"),
    ("saturated_steps", "stats", "saturated_steps"),
    ("lowest_after_push", "excursion", "lowest_after_push"), ("u_min", "thrust", "u_min"), ("u_max", "thrust", "u_max"),
    ("finite", "thrust", "finite"),
)
_PART = {name: (part, key) for name, part, key in _FLAT}


@dataclass(frozen=True)
class RunRecord:
    """One closed-loop run (lengths in m, angles in rad, times in s), composed of what measured it.

    ``spec`` is the :class:`RunSpec` flown; ``loop`` the :class:`~quadrotor_lib.course.metrics.LoopMetrics` of the
    flight (completed, settled, errors), ``excursion`` its :class:`~quadrotor_lib.course.metrics.PushExcursion`,
    ``stats`` the controller's :meth:`MPCStats.summary() <quadrotor_lib.engine.receding_horizon.MPCStats.summary>`
    (solve times, failures, recovery-mode steps) and ``saturated_steps`` (steps whose largest soft-row multiplier
    reached the price :math:`\\rho`), ``thrust`` the range of the applied thrusts and whether the
    flight stayed finite, ``faults`` the injected QP failures and the QP calls (runs with faults only).
    :meth:`flat` gives the flat record (the CSV columns); its names also read as attributes
    (``record.rms_tracking_error``, ``record.deepest_push_vy``, ``record.qp_failures``, ...).
    """

    spec: RunSpec
    loop: LoopMetrics
    excursion: PushExcursion
    stats: dict
    thrust: dict
    faults: dict | None = None  # injected failures and QP calls of a run with qp_failure_rate > 0

    def __getattr__(self, name: str):
        if name in _PART:
            part, key = _PART[name]
            value = object.__getattribute__(self, part)
            return value[key] if isinstance(value, dict) else getattr(value, key)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def flat(self) -> dict:
        """The record as one flat dict, in the CSV's column order."""
        return {name: getattr(self, name) for name, _, _ in _FLAT}


def run_one(controller: MPCController, spec: RunSpec) -> tuple[RunRecord, Flight]:
    """Fly ``spec`` with ``controller`` (reset first); the controller's horizon must match ``spec.horizon``."""
    if controller.horizon != spec.horizon:
        raise ValueError(f"controller horizon {controller.horizon} differs from spec.horizon {spec.horizon}")
    p = controller.params
    controller.reset()
    steps = int(round(spec.duration / p.dt))
    pushes = replace(PushModel.course(p, spec.push_scale), first_step=spec.push_phase) if spec.disturbance else None
    law = WrappedAngle(controller) if spec.wrapped else controller
    rng = ForcedPushRng(spec.seed, *spec.forced_push) if spec.forced_push is not None else None
    faults = None
    if spec.qp_failure_rate > 0:
        with random_qp_failures(spec.qp_failure_rate, seed=FAULT_SEED_OFFSET + spec.seed) as counter:
            flight = fly(np.zeros(NX), law, steps, pushes=pushes, seed=spec.seed, rng=rng, params=p)
        faults = {"injected": counter.injected, "calls": counter.calls}
    else:
        flight = fly(np.zeros(NX), law, steps, pushes=pushes, seed=spec.seed, rng=rng, params=p)
    z, u = flight.states, flight.controls
    m = loop_metrics(z, controller.reference_states[: steps + 1])
    s = controller.stats.summary()
    # steps where a soft altitude row's multiplier reached its price: the exact penalty's premise fails there
    price = controller.problem.state_bound_penalty or np.inf  # the price the controller's OCPs carry (None: none)
    s["saturated_steps"] = int(np.sum(np.asarray(controller.stats.max_bound_multiplier) >= (1 - 1e-6) * price))
    e = push_excursion(flight, p, window=controller.push_window)
    thrust = {"u_min": float(u.min()), "u_max": float(u.max()),
              "finite": bool(np.all(np.isfinite(z)) and np.all(np.isfinite(u)))}
    spec = RunSpec(int(spec.seed), float(spec.push_scale), int(spec.horizon), bool(spec.wrapped), spec.duration,
                   spec.disturbance, spec.forced_push, int(spec.push_phase), float(spec.qp_failure_rate))
    record = RunRecord(spec, m, e, s, thrust, faults)
    return record, flight


def _run_chunk(plan: Plan, controller_kwargs: dict, specs: tuple[RunSpec, ...]):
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
    task = partial(_run_chunk, Plan.of(plan, controller_kwargs.get("params")), controller_kwargs)
    return map_chunks(task, specs, executor=executor, processes=processes, chunk_size=chunk_size, progress=progress)


def _values(value, name: str, check) -> list:
    """``value`` as a list of checked values: a scalar gives one, a sequence its entries."""
    values = list(value) if isinstance(value, Sequence | range) and not isinstance(value, str) else [value]
    if not values:
        raise ValueError(f"{name} must not be empty")
    return [check(v, name) for v in values]


def _rate(value, name: str) -> float:
    rate = check_real(value, name, minimum=0.0)
    if rate > 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")
    return rate


def sweep(
    plan: SQPResult | tuple[np.ndarray, np.ndarray],
    seeds: Iterable[int] = range(100),
    *,
    push_scale: float | Sequence[float] = 1.0,
    horizon: int | Sequence[int] = 50,
    wrapped: bool | Sequence[bool] = False,
    qp_failure_rate: float | Sequence[float] = 0.0,
    duration: float = 10.0,
    disturbance: bool = True,
    executor: Executor | None = None,
    processes: int | None = None,
    progress: bool = False,
    **controller_kwargs,
) -> list[RunRecord]:
    """The disturbed looping flown once per seed (default seeds 0..99) for every combination of push scale,
    horizon, wrapped angle and QP failure rate (each a scalar or a sequence), in that order; see
    :func:`run_study`. Group the records with :func:`summarize`. ``robustness_study`` is the same function."""
    seeds = [int(s) for s in seeds]
    scales = _values(push_scale, "push_scale", lambda v, n: float(check_real(v, n, minimum=0.0)))
    horizons = _values(horizon, "horizon", check_positive_int)
    wraps = _values(wrapped, "wrapped", lambda v, n: bool(v))
    rates = _values(qp_failure_rate, "qp_failure_rate", _rate)
    specs = [RunSpec(s, a, n, w, float(duration), bool(disturbance), qp_failure_rate=f)
             for a in scales for n in horizons for w in wraps for f in rates for s in seeds]
    return run_study(plan, specs, executor=executor, processes=processes, progress=progress, **controller_kwargs)


robustness_study = sweep


def summarize(records: Sequence[RunRecord]) -> dict[str, float]:
    """Aggregate figures: completion rate, worst errors and altitudes, solve times, failures, the share of the
    steps that called the QP backend, recovery mode."""
    if not records:
        raise ValueError("summarize needs at least one record")
    flat = [r.flat() for r in records]
    cols = {k: np.array([f[k] for f in flat]) for k in flat[0]}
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
        "lowest_after_push": float(np.nanmin(cols["lowest_after_push"]))
        if np.isfinite(cols["lowest_after_push"]).any() else float("nan"),
        "max_bound_multiplier": float(cols["max_bound_multiplier"].max()),
        "max_solve_time": float(cols["max_solve_time"].max()),
        "median_solve_time": float(np.median(cols["median_solve_time"])),
        "p99_solve_time": float(np.median(cols["p99_solve_time"])),
        "qp_failures": int(cols["qp_failures"].sum()),
        "backend_step_share": float(cols["backend_steps"].sum() / max(cols["steps"].sum(), 1)),
        "saturated_step_share": float(cols["saturated_steps"].sum() / max(cols["steps"].sum(), 1)),
        "runs_with_recovery": int((cols["recovery_steps"] > 0).sum()),
        "mean_recovery_steps": float(cols["recovery_steps"].mean()),
        "u_min": float(cols["u_min"].min()),
        "u_max": float(cols["u_max"].max()),
        "all_finite": bool(cols["finite"].all()),
    }

