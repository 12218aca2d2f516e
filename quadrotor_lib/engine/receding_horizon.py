r"""The receding-horizon core any system can use: :class:`RecedingHorizon` and its :class:`MPCStats`.

At control step :math:`i`, with measured state :math:`\hat x` and the reference window
:math:`(\bar x_{0:N}, \bar u_{0:N-1})`, one of the controller's problems (same sizes and bound layout;
e.g. tracking and recovery weights) is updated to :math:`x_0 = \hat x` and solved by
:func:`~quadrotor_lib.engine.solver.solve_sqp` from the warm start, and :math:`u_0` is applied:

- **warm start**: the previous primal solution and costates shifted by the steps elapsed (the last
  knots repeat the reference), and the QP working set shifted the same way
  (:meth:`~quadrotor_lib.engine.solver.OCPQP.shift_working_set`), plus the rows the previous solve needed
  beyond its own shifted set, at the same stages (an active set anchored to the end of the horizon
  stays there). ``align(rows, z)`` may move the shifted states to the measurement's branch (an
  angle). A call whose time index does not move forward cold-starts from the reference;
- **fallback**: when the solve's status is not usable (a QP failure) or its result not finite,
  ``fallback(z, i, U, predicted)`` gives the control (default: the next control of the shifted
  previous plan, ``default_control`` before any solve), with ``U`` the shifted controls (None
  before any solve) and ``predicted`` the state the last solve expected now;
- the applied control is always finite and within the problem's control bounds, and every step
  is recorded once in :class:`MPCStats`. Hard state bounds must hold at the measured state
  (``OptimalControlProblem.update`` raises otherwise): give a controller soft state bounds.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from .ocp import OptimalControlProblem
from .solver import OCPQP, SQPOptions, SQPResult, solve_sqp
from .solver.qp import load_kernels

__all__ = ["TIME_PARTS", "MPCStats", "RecedingHorizon", "StepRecord"]


@dataclass(frozen=True)
class StepRecord:
    """One control step of a receding-horizon controller (see :class:`MPCStats`)."""

    solve_time: float
    preparation_time: float
    feedback_time: float
    sqp_iterations: int
    qp_status: str
    failed: bool
    cost: float
    max_slack: float
    qp_rows: int
    backend_solves: int
    kkt_solves: int
    mode: str
    max_bound_multiplier: float = 0.0
    controller_time: float = 0.0  # the caller's work before the step (``started``), e.g. the reference window
    warm_start_time: float = 0.0
    update_time: float = 0.0  # the problem's new measurement, reference and bounds
    sqp_time: float = 0.0  # the whole SQP solve: preparation, feedback and the SQP's own work
    bookkeeping_time: float = 0.0  # the fallback test (and control, after a failure), the warm start kept


#: The parts of a step's time, in order; their sum is the step's ``solve_time`` (the SQP's part split in three).
TIME_PARTS = ("controller", "warm_start", "update", "preparation", "feedback", "sqp_other", "bookkeeping")

_STEP_FIELDS = frozenset(f.name for f in fields(StepRecord))


@dataclass
class MPCStats:
    """Per-step statistics of a receding-horizon controller: one :class:`StepRecord` per call, and each of its
    fields as a list over the steps (``stats.solve_time``, ``stats.kkt_solves``, ...).

    ``qp_rows`` is the number of bound rows of the step's last QP (those at their bound in the
    active-set solution, or those sent to the backend); ``backend_solves`` the QPs of the step that
    went to the backend, ``kkt_solves`` the KKT factorizations of the active-set and interior-point
    methods; ``mode`` the problem solved (e.g. ``"tracking"`` or ``"recovery"``); ``max_slack`` the
    largest violation of the soft state bounds by the solution (of hard ones, after an elastic phase);
    ``max_bound_multiplier`` the largest state-bound multiplier of the solution (with soft bounds: to compare
    with their exact-penalty weight).
    """

    steps: list[StepRecord] = field(default_factory=list)

    def __getattr__(self, name: str) -> list:
        if name in _STEP_FIELDS:
            return [getattr(step, name) for step in self.steps]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def record(self, result: SQPResult, clock: dict[str, float], *, failed: bool, mode: str, max_slack: float) -> None:
        """Append one step: its SQP ``result``, the times ``clock`` of its parts (s; ``controller``,
        ``warm_start``, ``update``, ``sqp``, ``bookkeeping``) and what the controller made of it."""
        last = result.history[-1] if result.history else None
        self.steps.append(StepRecord(
            solve_time=sum(clock.values()), preparation_time=result.preparation_time,
            feedback_time=result.feedback_time, controller_time=clock["controller"],
            warm_start_time=clock["warm_start"], update_time=clock["update"], sqp_time=clock["sqp"],
            bookkeeping_time=clock["bookkeeping"],
            sqp_iterations=result.iterations, qp_status=last.qp_status if last is not None else str(result.status),
            failed=failed, cost=result.cost, max_slack=max_slack, qp_rows=last.qp_rows if last is not None else 0,
            backend_solves=sum(h.qp_solves for h in result.history),
            kkt_solves=sum(h.kkt_solves for h in result.history), mode=mode,
            max_bound_multiplier=float(np.abs(result.state_bound_multipliers).max(initial=0.0)) if not failed else 0.0))

    def time_breakdown(self) -> dict[str, float]:
        """Mean time per step (s) of each part of :data:`TIME_PARTS`: they add up to the mean ``solve_time``
        (``sqp_other``: the SQP's time outside preparation and feedback, e.g. its start and its result)."""
        if not self.steps:
            return dict.fromkeys(TIME_PARTS, 0.0)
        parts = {"controller": self.controller_time, "warm_start": self.warm_start_time,
                 "update": self.update_time, "preparation": self.preparation_time, "feedback": self.feedback_time,
                 "sqp_other": [s.sqp_time - s.preparation_time - s.feedback_time for s in self.steps],
                 "bookkeeping": self.bookkeeping_time}
        return {name: float(np.mean(parts[name])) for name in TIME_PARTS}

    @property
    def recovering(self) -> list[bool]:
        """Per step: True when the recovery problem was solved."""
        return [m == "recovery" for m in self.mode]

    @property
    def failures(self) -> int:
        """Number of steps where the solve failed and the fallback was applied."""
        return int(sum(self.failed))

    def summary(self) -> dict[str, float]:
        """Median, 99th percentile and maximum step time (s), the same for its preparation (linearization,
        QP assembly) and feedback (QP solves) parts, mean iterations, failures, steps that called the QP
        backend, steps in recovery mode, the largest state-bound multiplier."""
        def times(values: list[float]) -> np.ndarray:
            return np.asarray(values) if values else np.zeros(1)

        t, prep, feed = times(self.solve_time), times(self.preparation_time), times(self.feedback_time)
        return {
            "steps": len(self.solve_time),
            "median_solve_time": float(np.median(t)),
            "p99_solve_time": float(np.percentile(t, 99)),
            "max_solve_time": float(t.max()),
            "median_preparation_time": float(np.median(prep)),
            "p99_preparation_time": float(np.percentile(prep, 99)),
            "median_feedback_time": float(np.median(feed)),
            "p99_feedback_time": float(np.percentile(feed, 99)),
            "mean_sqp_iterations": float(np.mean(self.sqp_iterations)) if self.sqp_iterations else 0.0,
            "failures": self.failures,
            "backend_steps": int(sum(n > 0 for n in self.backend_solves)),
            "recovery_steps": int(sum(self.recovering)),
            "max_bound_multiplier": float(max(self.max_bound_multiplier, default=0.0)),
        }


Fallback = Callable[[np.ndarray, int, "np.ndarray | None", "np.ndarray | None"], np.ndarray]


class RecedingHorizon:
    """The receding-horizon loop over ``problems`` (name -> OCP, same sizes and bound layout) (module docstring).

    ``options`` are the SQP settings of every step; ``default_control`` is applied in place of a
    non-finite control and by the default fallback before any solve.
    """

    def __init__(self, problems: Mapping[str, OptimalControlProblem], options: SQPOptions, *,
                 default_control: np.ndarray, align: Callable[[np.ndarray, np.ndarray], None] | None = None,
                 fallback: Fallback | None = None) -> None:
        if not isinstance(problems, Mapping) or not problems:
            raise TypeError("problems must be a non-empty mapping of names to OptimalControlProblem objects")
        if not all(isinstance(p, OptimalControlProblem) for p in problems.values()):
            raise TypeError("problems must map names to OptimalControlProblem objects")
        if not isinstance(options, SQPOptions):
            raise TypeError(f"options must be an SQPOptions, got {type(options).__name__}")
        self.problems = dict(problems)
        self.qps = {name: OCPQP(problem) for name, problem in self.problems.items()}
        first, layout = next(iter(self.problems.values())), next(iter(self.qps.values()))
        for name, qp in self.qps.items():
            same = (qp.N, qp.nx, qp.nu) == (layout.N, layout.nx, layout.nu) and np.array_equal(
                qp.bound_key, layout.bound_key) and np.array_equal(qp.bound_stage, layout.bound_stage)
            if not same:
                raise ValueError(f"problems[{name!r}] must have the sizes and the bound layout of the first problem")
        self.horizon, self.nx = first.horizon, first.nx
        self.u_min, self.u_max = (bound[0] for bound in first.control_bounds())
        self.options, self.align, self.fallback = options, align, fallback or self.shifted_plan
        self.default_control = np.asarray(default_control, dtype=float)
        if self.default_control.shape != (first.nu,) or not np.all(np.isfinite(self.default_control)):
            raise ValueError(f"default_control must be a finite array of shape ({first.nu},), got {default_control!r}")
        load_kernels()  # before the first step, not in it
        self.reset()

    def reset(self) -> None:
        """Forget the warm start and the statistics."""
        self._X = self._U = self._lam = self._working_set = None
        self._drift = self._shifted = self._predicted = None
        self._last_i: int | None = None
        self.stats = MPCStats()
        self.last_result: SQPResult | None = None

    def shifted_plan(self, z, i, U, predicted) -> np.ndarray:
        """The default fallback: the next control of the shifted previous plan (``default_control`` before any)."""
        return self.default_control.copy() if U is None else U[0]

    def _warm_start(self, z: np.ndarray, i: int, x_ref: np.ndarray, u_ref: np.ndarray, qp: OCPQP):
        """States, controls, costates and working set of the previous solve, shifted to step ``i``."""
        if self._X is None or self._last_i is None or i <= self._last_i:
            X, U = x_ref.copy(), u_ref.copy()
            X[0] = z
            self._shifted = self._drift = self._predicted = None
            return X, U, None, None
        N = self.horizon
        shift = min(i - self._last_i, N)
        X = np.vstack([self._X[shift:], x_ref[-shift:]])
        U = np.vstack([self._U[shift:], u_ref[-shift:]])
        lam = np.vstack([self._lam[shift:], np.repeat(self._lam[-1:], shift, axis=0)])
        if self.align is not None:
            self.align(X[: N + 1 - shift], z)
        self._predicted = X[0].copy()  # where the last solve expected to be now (the fallback's reference)
        X[0] = z
        ws = None if self._working_set is None else qp.shift_working_set(self._working_set, shift)
        self._shifted = ws
        if ws is not None and self._drift is not None:
            ws = ws | self._drift
        return X, U, lam, ws

    def step(self, z: np.ndarray, i: int, x_ref: np.ndarray, u_ref: np.ndarray, *, mode: str | None = None,
             x_min: np.ndarray | None = None, started: float | None = None) -> np.ndarray:
        """The control at step ``i`` for the measured state ``z`` and the reference window ``x_ref`` (N+1, nx),
        ``u_ref`` (N, nu), solving the problem ``mode`` (default: the first), with new lower state bounds
        ``x_min`` (N+1, nx) if given. ``started``: the ``time.perf_counter()`` at which the caller took the
        measurement (its work since counts as the step's ``controller`` time; default: now)."""
        clock = {"controller": 0.0}
        t0 = time.perf_counter()
        if started is not None:
            clock["controller"] = t0 - started
        mode = next(iter(self.problems)) if mode is None else mode
        prob, qp = self.problems[mode], self.qps[mode]
        X, U, lam, working_set = self._warm_start(z, i, x_ref, u_ref, qp)
        t1 = time.perf_counter()
        if x_min is None:
            prob.update(x0=z, x_ref=x_ref, u_ref=u_ref)
        else:
            prob.update(x0=z, x_ref=x_ref, u_ref=u_ref, x_min=x_min)
            qp.update_bounds(prob)
        t2 = time.perf_counter()
        result = solve_sqp(prob, X, U, self.options, costate_guess=lam, qp=qp, working_set=working_set)
        t3 = time.perf_counter()
        clock.update(warm_start=t1 - t0, update=t2 - t1, sqp=t3 - t2)
        ok = bool(result.status.usable and np.all(np.isfinite(result.controls)) and np.all(np.isfinite(result.states)))
        if ok:
            self._X, self._U, self._lam = result.states, result.controls, result.costates
            self._working_set = result.working_set
            self._drift = None if self._shifted is None else result.working_set & ~self._shifted
            u = result.controls[0]
        else:
            u = self.fallback(z, i, None if self._U is None else U, self._predicted)
            self._X, self._U = X, U
            self._lam = lam if lam is not None else np.zeros((self.horizon + 1, self.nx))
            self._working_set = working_set
        self._last_i = i
        u = np.clip(np.nan_to_num(np.where(np.isnan(u), self.default_control, u)), self.u_min, self.u_max)
        self.last_result = result
        soft = ok and (prob.state_bound_penalty is not None or result.elastic_penalty is not None)
        slack = float(prob.state_bound_violation(result.states).max()) if soft else 0.0
        clock["bookkeeping"] = time.perf_counter() - t3
        self.stats.record(result, clock, failed=not ok, mode=mode, max_slack=slack)
        return u
