r"""Real-time MPC that tracks a plan (any feasible state/control trajectory of the quadrotor).

At control step :math:`i`, with measured state :math:`\hat x`, the controller solves

.. math::

    \min_{x, u}\; \sum_{k=0}^{N-1} \|x_k - x^\star_{i+k}\|_{Q}^2 + \|u_k - u^\star_{i+k}\|_{R}^2
        + \|x_N - x^\star_{i+N}\|_{Q_N}^2
        + \rho \sum_{k=1}^{N} \max(0,\; y_{\min} + b_k - p_{y,k})

    \text{s.t.}\; x_0 = \hat x,\; x_{k+1} = F(x_k, u_k),\; u_{\min} \le u_k \le u_{\max},

and applies :math:`u_0` (the receding-horizon control law). The plan
:math:`(x^\star, u^\star)` is an explicit input (e.g. the Part-1 optimum from
:func:`~quadrotor_lib.looping.solve_looping`); past its end the reference holds its final
state as a hover.

**Angle invariance.** :math:`\theta` and :math:`\theta + 2\pi n` are the same attitude. The
measured angle is lifted to the branch nearest the reference angle of the current step,
:math:`\theta \leftarrow \theta + 2\pi\,\mathrm{round}((\theta^\star_i - \theta)/2\pi)`, and the
warm start is moved to the same branch, so a raw, wrapped or :math:`2\pi`-shifted
measurement gives the same thrusts, and the controller always turns the short way to the
reference attitude (never a full extra circle, e.g. at hover past the plan's end).

**Robust altitude bound** (``min_altitude``): :math:`p_{y,k} \ge y_{\min} + b_k` on the
predicted knots, the back-off :math:`b_k` derived from the push bound (on :math:`v_y` and
:math:`\omega`), :math:`\Delta t` and the thrust and attitude headroom of the plan near the
ground (:mod:`~quadrotor_lib.tightening` gives the derivation and what it guarantees).
The bound stays soft (exact L1 penalty :math:`\rho`, larger than the multipliers of the hard
problem), so the QP is feasible after any push. A push bound of zero gives the nominal soft
bound.

**Recovery mode** (``recovery_mode``, on by default). The tracking weights are tuned for the course
pushes: the position is weighted ten times the attitude, so that the loop is flown where the plan
flies it. Far from the reference, after pushes several times the course's, that cost asks for
large tilts to bring the position back; the thrust that tilt needs no longer holds the altitude,
the differential thrust left cannot stop the rotation in time, and the flight swings off by
metres (a horizon of 100 steps does the same, and so did the SQP-mode MPC iterated to
convergence on the deepest runs we tried: it is this cost's choice, not the real-time
iteration's). While the position error :math:`\|(p_x, p_y) - (p_x^\star, p_y^\star)\|` exceeds
``RecoveryMode.enter`` the controller tracks with the attitude weights (of :math:`\theta, \omega`)
scaled by ``RecoveryMode.attitude_scale``, until the error is back below ``RecoveryMode.leave``
(hysteresis): attitude first, then position, as a cascaded controller
does. Under the course pushes the error rarely reaches the threshold, so those flights keep the
tracking weights (``benchmarks/bench_excursions.py`` measures both). The thresholds were chosen on
the course vehicle; the benchmark also flies a heavier one (m = 0.6 kg), where the tail of the
hard-push runs improves too but the median flight returns more slowly. It is a gain schedule,
without a stability proof of its own, and its gain is statistical: single runs can go either way.
Re-check it for another vehicle, or pass ``recovery_mode=None``.

- **Warm start**: the previous primal solution and costates are shifted by one step
  (the last knot repeats the reference), and so is the QP working set (the bound rows
  active or crossed in the previous solve): it is where the active-set solve of the QP
  (:mod:`~quadrotor_lib.solver.active_set`) starts. The rows the previous solve needed
  beyond its shifted set are proposed again at the same stages: an active set anchored to
  the end of the horizon (the terminal cost's) stays where it is instead of moving one
  stage towards the start. On the robust Bonus this cut the mean number of KKT solves
  per step from 3.2 to 2.0 and 1.9 (seeds 0 and 1).
- **Real-time iteration** (``mode="rti"``): one SQP iteration (one QP, full step) per
  control step, the standard RTI scheme (Diehl, Bock and Schlöder 2005); ``mode="sqp"``
  iterates to convergence (with the filter line search, at most 20 iterations) within a
  time budget of ``SQP_TIME_BUDGET`` per step. A call whose time index does not move
  forward (e.g. the first step of a new run) cold-starts from the reference.
- **Latency split**: ``stats.preparation_time`` (linearization, QP assembly) and
  ``stats.feedback_time`` (QP solves) per step, as acados reports an RTI step.
- **Fallback**: if the QP fails, the controller counts the failure and applies the next
  control of the shifted previous plan (hover before any solve); with the robust altitude
  bound, it applies instead the recovery the back-off assumes around the shifted prediction
  (:func:`~quadrotor_lib.tightening.recovery_thrust`: the thrust headroom spent against the
  deviation a push caused) where that prediction is near the ground, and raises the collective
  wherever the worst push would take :math:`p_y` two steps ahead below the bound
  (:func:`~quadrotor_lib.tightening.altitude_guard`), so a failed QP right after a push keeps
  the altitude.
  The returned control is always finite and inside the thrust bounds.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.linalg import solve_discrete_are

from .checks import check_positive_int, check_real, check_vector
from .disturbance import PushModel
from .model import NU, NX, QuadrotorParams, check_params, dynamics_jacobians, hover_thrust
from .quadrotor import ALTITUDE, THETA, altitude_bounds, quadrotor_ocp
from .solver import OCPQP, SQPOptions, SQPResult, solve_sqp
from .tightening import RecoveryHeadroom, altitude_backoff, altitude_guard, recovery_headroom, recovery_thrust

__all__ = ["MPCController", "MPCStats", "MPCWeights", "RecoveryMode", "plan_arrays"]

# s, per control step in mode="sqp". A step can overrun it by the QP in flight and the bookkeeping:
# with 12 ms the disturbed run's p99 was 15-19 ms on the 2-core benchmark machine, with 8 ms about
# 10 ms (max 13 ms), for the same tracking error (benchmarks/bench_mpc.py).
SQP_TIME_BUDGET = 0.008


@dataclass(frozen=True)
class MPCWeights:
    """Diagonal weights of the MPC tracking cost (state order ``[px, vx, py, vy, theta, omega]``).

    Attributes
    ----------
    q, r : tuples of floats
        Diagonals of the stage weights :math:`Q` and :math:`R`.
    terminal : {"lqr"} or float
        :math:`Q_N`: ``"lqr"`` (default) is the cost-to-go :math:`P` of the discrete-time LQR
        of the hover, the solution of the Riccati equation
        :math:`P = Q + A^\top P A - A^\top P B (R + B^\top P B)^{-1} B^\top P A` at the
        linearization :math:`(A, B)` of the Euler model at hover; a number :math:`s` gives
        :math:`Q_N = s\\,Q`.
    """

    q: tuple[float, ...] = (200.0, 10.0, 200.0, 10.0, 20.0, 1.0)
    r: tuple[float, float] = (0.1, 0.1)
    terminal: str | float = "lqr"

    def __post_init__(self) -> None:
        check_vector(self.q, "MPCWeights.q", NX, minimum=0.0)
        r = check_vector(self.r, "MPCWeights.r", NU, minimum=0.0)
        if not np.all(r > 0):
            raise ValueError(f"MPCWeights.r must be positive (strictly convex QPs), got {self.r}")
        if self.terminal != "lqr":
            check_real(self.terminal, "MPCWeights.terminal (a scale, or 'lqr')", minimum=0.0)

    @property
    def Q(self) -> np.ndarray:
        return np.diag(np.asarray(self.q, dtype=float))

    @property
    def R(self) -> np.ndarray:
        return np.diag(np.asarray(self.r, dtype=float))

    def terminal_weight(self, params: QuadrotorParams | None = None) -> np.ndarray:
        """:math:`Q_N` for the model ``params`` (see ``terminal``)."""
        if self.terminal != "lqr":
            return float(self.terminal) * self.Q
        p = check_params(params)
        A, B = dynamics_jacobians(np.zeros(NX), np.full(NU, hover_thrust(p)), p)
        P = solve_discrete_are(A, B, self.Q, self.R)
        return 0.5 * (P + P.T)


@dataclass(frozen=True)
class RecoveryMode:
    r"""When the :class:`MPCController` tracks attitude first (module docstring, "Recovery mode";
    ``MPCController(recovery_mode=...)``).

    Attributes
    ----------
    enter : float
        Position error (m) above which the recovery weights are used.
    leave : float
        Position error (m) below which the tracking weights are used again (at most ``enter``).
    attitude_scale : float
        Factor on the weights of :math:`\theta` and :math:`\omega` (stage and LQR terminal) while
        recovering.
    """

    enter: float = 0.5
    leave: float = 0.25
    attitude_scale: float = 5.0

    def __post_init__(self) -> None:
        check_real(self.enter, "RecoveryMode.enter", minimum=0.0, strict=True)
        check_real(self.leave, "RecoveryMode.leave", minimum=0.0)
        if self.leave > self.enter:
            raise ValueError(f"RecoveryMode.leave ({self.leave}) must be at most RecoveryMode.enter ({self.enter})")
        check_real(self.attitude_scale, "RecoveryMode.attitude_scale", minimum=0.0, strict=True)

    def weights(self, tracking: MPCWeights) -> MPCWeights:
        """The recovery weights: ``tracking`` with the attitude weights scaled."""
        q = tuple(w * (self.attitude_scale if k >= THETA else 1.0) for k, w in enumerate(tracking.q))
        return replace(tracking, q=q)


@dataclass
class MPCStats:
    """Per-step statistics of an :class:`MPCController` (one entry per call).

    ``qp_rows`` is the number of bound rows of the step's last QP: those at their bound in the
    active-set solution, or those sent to the backend (0: an equality-only QP);
    ``backend_solves`` the QPs of the step that went to the backend (0 when the active-set
    path of :mod:`~quadrotor_lib.solver.active_set` solved them all), ``kkt_solves`` the
    banded KKT solves of that path, ``recovering`` whether the step used the recovery weights.
    """

    solve_time: list[float] = field(default_factory=list)
    preparation_time: list[float] = field(default_factory=list)
    feedback_time: list[float] = field(default_factory=list)
    sqp_iterations: list[int] = field(default_factory=list)
    qp_status: list[str] = field(default_factory=list)
    failed: list[bool] = field(default_factory=list)
    cost: list[float] = field(default_factory=list)
    max_slack: list[float] = field(default_factory=list)
    qp_rows: list[int] = field(default_factory=list)
    backend_solves: list[int] = field(default_factory=list)
    kkt_solves: list[int] = field(default_factory=list)
    recovering: list[bool] = field(default_factory=list)

    @property
    def failures(self) -> int:
        """Number of steps where the QP failed and the fallback was applied."""
        return int(sum(self.failed))

    def summary(self) -> dict[str, float]:
        """Median, 99th percentile and maximum step time (s), the same for its preparation
        (linearization, QP assembly) and feedback (QP solves) parts, mean iterations, failures, steps in
        recovery mode."""
        t = np.asarray(self.solve_time) if self.solve_time else np.zeros(1)
        prep = np.asarray(self.preparation_time) if self.preparation_time else np.zeros(1)
        feed = np.asarray(self.feedback_time) if self.feedback_time else np.zeros(1)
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
            "recovery_steps": int(sum(self.recovering)),
        }


def plan_arrays(plan) -> tuple[np.ndarray, np.ndarray]:
    """Checked copies ``(states (T+1, 6), controls (T, 2))`` of a plan (an SQPResult or a pair)."""
    if isinstance(plan, SQPResult):
        plan_x, plan_u = plan.states, plan.controls
    elif isinstance(plan, tuple | list) and len(plan) == 2:
        plan_x, plan_u = (np.asarray(a, dtype=float) for a in plan)
    else:
        raise TypeError(f"plan must be an SQPResult or a pair (states, controls), got {type(plan).__name__}")
    if plan_x.ndim != 2 or plan_x.shape[1] != NX or plan_u.shape != (len(plan_x) - 1, NU):
        raise ValueError(f"plan must be (states (T+1, {NX}), controls (T, {NU})), got {plan_x.shape}, {plan_u.shape}")
    if not (np.all(np.isfinite(plan_x)) and np.all(np.isfinite(plan_u))):
        raise ValueError("plan states and controls must be finite (no NaN or inf)")
    return np.array(plan_x), np.array(plan_u)


class MPCController:
    """Receding-horizon controller callable as ``controller(z, i) -> u`` by :func:`simulate`.

    Parameters
    ----------
    plan : SQPResult or (states (T+1, 6), controls (T, 2))
        The trajectory to track, e.g. ``solve_looping()`` (Part 1) or
        ``solve_looping(min_altitude=0.0)`` (Bonus).
    params : QuadrotorParams, optional
        Model parameters (course values by default).
    horizon : int
        Prediction horizon :math:`N` (steps).
    mode : {"rti", "sqp"}
        One SQP iteration per step, or SQP to convergence.
    min_altitude : float, optional
        Lower bound :math:`y_{\\min}` on :math:`p_y`, soft and tightened against ``pushes``.
    pushes : PushModel, optional
        The disturbance the altitude bound is made robust to. Default: the course's
        (:meth:`PushModel.course`); ``PushModel(bound=(0, 0, 0))`` gives the nominal bound.
    constraint_horizon : int or None
        The altitude bound is imposed on knots :math:`1..N_c` only (``None``: all
        :math:`N`, the default). Fewer knots mean fewer QP rows but less room to plan the
        recovery from a push that also turns the body, which can then dip below the bound.
    weights : MPCWeights, optional
        Tracking weights.
    recovery_mode : RecoveryMode or None
        Attitude-first weights while the position error is large (default :class:`RecoveryMode`);
        ``None``: the tracking weights at every step.
    slack_penalty : float
        L1 weight :math:`\\rho` of the soft altitude constraint. The default 1e5 outbids the
        tracking cost of a rotation error at the loop exit (with 1e4 a push there still cost
        9 mm of altitude).
    qp_solver : str, optional
        qpsolvers backend for the QPs whose active set does not settle (overrides
        ``sqp_options.qp_solver``; default Clarabel).
    sqp_options : SQPOptions, optional
        SQP settings. Default: Gauss-Newton Hessian (the residuals of a feasible plan are
        small, and every QP is convex with no re-solve); in ``"sqp"`` mode at most 20
        iterations and a time budget of ``SQP_TIME_BUDGET`` (8 ms) per step, after which the
        last accepted iterate is applied (status ``time_limit``; the flight then depends on
        the machine's speed); ``"rti"`` mode forces one iteration, full steps, no budget and no
        KKT evaluation at the returned iterate (``final_kkt_measures=False``).
    lift_angle : bool
        Lift the measured angle to the reference branch (default). ``False`` takes it as
        measured, for comparison only: a wrapped or shifted measurement then makes the
        controller turn full circles.
    """

    def __init__(
        self,
        plan: SQPResult | tuple[np.ndarray, np.ndarray],
        params: QuadrotorParams | None = None,
        horizon: int = 50,
        mode: str = "rti",
        min_altitude: float | None = None,
        pushes: PushModel | None = None,
        constraint_horizon: int | None = None,
        weights: MPCWeights | None = None,
        recovery_mode: RecoveryMode | None = RecoveryMode(),
        slack_penalty: float = 1e5,
        qp_solver: str | None = None,
        sqp_options: SQPOptions | None = None,
        lift_angle: bool = True,
    ) -> None:
        p = check_params(params)
        horizon = check_positive_int(horizon, "horizon")
        if mode not in ("rti", "sqp"):
            raise ValueError(f"mode must be 'rti' or 'sqp', got {mode!r}")
        if min_altitude is not None:
            min_altitude = check_real(min_altitude, "min_altitude")
        slack_penalty = check_real(slack_penalty, "slack_penalty", minimum=0.0, strict=True)
        if pushes is not None and not isinstance(pushes, PushModel):
            raise TypeError(f"pushes must be a PushModel or None, got {type(pushes).__name__}")
        if weights is not None and not isinstance(weights, MPCWeights):
            raise TypeError(f"weights must be an MPCWeights, got {type(weights).__name__}")
        if recovery_mode is not None and not isinstance(recovery_mode, RecoveryMode):
            raise TypeError(f"recovery_mode must be a RecoveryMode or None, got {type(recovery_mode).__name__}")
        if sqp_options is not None and not isinstance(sqp_options, SQPOptions):
            raise TypeError(f"sqp_options must be an SQPOptions, got {type(sqp_options).__name__}")
        self.params, self.horizon, self.mode, self.min_altitude = p, horizon, mode, min_altitude
        self.lift = bool(lift_angle)
        n_c = horizon if constraint_horizon is None else check_positive_int(constraint_horizon, "constraint_horizon")
        self.constraint_horizon = min(n_c, horizon)
        self.pushes = pushes if pushes is not None else PushModel.course(p)
        self.weights = weights or MPCWeights()
        plan_x, plan_u = plan_arrays(plan)
        hover_x = plan_x[-1].copy()
        hover_x[[1, 3, 5]] = 0.0
        pad = horizon + 1
        self.reference_states = np.vstack([plan_x, np.repeat(hover_x[None], pad, axis=0)])
        self.reference_controls = np.vstack([plan_u, np.full((pad, NU), hover_thrust(p))])
        self.plan_length = len(plan_u)
        self.headroom: RecoveryHeadroom | None = None  # the recovery the back-off assumes (tightening)
        if min_altitude is not None and not self.pushes.is_zero:  # the plan's headroom near the ground
            self.headroom = recovery_headroom(plan_x, plan_u, min_altitude, self.pushes, p, horizon)
            self.recovery, self.backoff = float(self.headroom.acceleration[0]), self.headroom.backoff
            if self.pushes.period is not None and self.headroom.recovery_steps > self.pushes.period:
                warnings.warn(f"the recovery from a push takes {self.headroom.recovery_steps} steps, more than the "
                              f"push period ({self.pushes.period}): the altitude bound is not guaranteed", stacklevel=2)
        else:  # hover headroom
            self.recovery = 2.0 * p.u_max / p.mass - p.gravity
            self.backoff = altitude_backoff(self.pushes, p, horizon, self.recovery)
        self.recovery_mode = recovery_mode
        bound = None if min_altitude is None else self.altitude_bound(0)
        penalty = slack_penalty if min_altitude is not None else None

        def problem(w: MPCWeights, name: str):
            return quadrotor_ocp(
                p, horizon, plan_x[0], w.Q, w.R, w.terminal_weight(p), self.reference_states[: horizon + 1],
                self.reference_controls[:horizon], min_altitude=bound, state_bound_penalty=penalty, name=name,
            )

        # one problem and QP structure per weight set (same layout: the warm start carries over)
        self._problems = {False: problem(self.weights, "mpc")}
        if recovery_mode is not None:
            self._problems[True] = problem(recovery_mode.weights(self.weights), "mpc (recovery)")
        self._qps = {k: OCPQP(v) for k, v in self._problems.items()}
        base = sqp_options or SQPOptions(hessian="gauss-newton", max_iterations=20, max_time=SQP_TIME_BUDGET)
        if qp_solver is not None:
            base = replace(base, qp_solver=qp_solver)
        # RTI: one QP and no time budget, so a run does not depend on the machine's load
        rti = replace(base, max_iterations=1, line_search=False, max_time=None, final_kkt_measures=False)
        self.sqp_options = rti if mode == "rti" else base
        self.reset()

    @property
    def problem(self):
        """The OCP solved at the last step (the tracking one before the first step)."""
        return self._problems[self.recovering]

    @property
    def qp(self) -> OCPQP:
        """The QP structure of :attr:`problem`."""
        return self._qps[self.recovering]

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the warm start and the statistics."""
        self._X: np.ndarray | None = None
        self._U: np.ndarray | None = None
        self._lam: np.ndarray | None = None
        self._working_set: np.ndarray | None = None
        self._drift: np.ndarray | None = None
        self._shifted: np.ndarray | None = None
        self._predicted: np.ndarray | None = None
        self._last_i: int | None = None
        self.recovering = False
        self.stats = MPCStats()
        self.last_result: SQPResult | None = None

    def reference_window(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Reference states (N+1, 6) and controls (N, 2) seen at step ``i``."""
        last_x, last_u = len(self.reference_states) - 1, len(self.reference_controls) - 1
        xs = self.reference_states[np.minimum(np.arange(i, i + self.horizon + 1), last_x)]
        us = self.reference_controls[np.minimum(np.arange(i, i + self.horizon), last_u)]
        return xs, us

    def altitude_bound(self, i: int) -> np.ndarray:
        """Tightened lower bound :math:`y_{\\min} + b_k` on :math:`p_{y,k}`, :math:`k = 0..N`, at step ``i``.

        :math:`-\\infty` (no bound) past the constraint horizon :math:`N_c`.

        Knot :math:`k` holds the state after step :math:`i+k-1`, whose velocity a push at that
        step hits; the first such knot :math:`j` starts the back-off ramp :math:`b(k-j)`.
        """
        if self.min_altitude is None:
            raise ValueError("altitude_bound needs min_altitude")
        N = self.horizon
        hit = self.pushes.is_push_step(i + np.arange(N))  # velocity of knot k = 1..N pushed
        m = np.zeros(N + 1, dtype=int)
        if not self.pushes.is_zero and hit.any():
            j = 1 + int(np.argmax(hit))
            m = np.clip(np.arange(N + 1) - j, 0, N)
        bound = self.min_altitude + self.backoff[m]
        bound[self.constraint_horizon + 1 :] = -np.inf
        return bound

    @staticmethod
    def lift_angle(theta: float, reference: float) -> float:
        """The angle :math:`\\theta + 2\\pi n` nearest ``reference``."""
        return theta + 2 * np.pi * np.round((reference - theta) / (2 * np.pi))

    def _warm_start(self, z: np.ndarray, i: int, x_ref: np.ndarray, u_ref: np.ndarray):
        """States, controls, costates and QP working set of the previous solve, shifted to step ``i``.

        Cold start (reference, no costates, no working set) on the first call, and when time
        does not move forward (a new run).
        """
        if self._X is None or self._last_i is None or i <= self._last_i:
            X, U = x_ref.copy(), u_ref.copy()
            X[0] = z
            self._shifted = self._drift = self._predicted = None
            return X, U, None, None
        shift = min(i - self._last_i, self.horizon)
        X = np.vstack([self._X[shift:], x_ref[-shift:]])
        U = np.vstack([self._U[shift:], u_ref[-shift:]])
        lam = np.vstack([self._lam[shift:], np.repeat(self._lam[-1:], shift, axis=0)])
        # the predicted angles follow the branch the measurement was lifted to
        X[: self.horizon + 1 - shift, THETA] += self.lift_angle(X[0, THETA], z[THETA]) - X[0, THETA]
        self._predicted = X[0].copy()  # where the last solve expected to be now (the fallback's reference)
        X[0] = z
        ws = None if self._working_set is None else self.qp.shift_working_set(self._working_set, shift)
        self._shifted = ws
        if ws is not None and self._drift is not None:
            ws = ws | self._drift
        return X, U, lam, ws

    def _fallback(self, z: np.ndarray, i: int, U: np.ndarray) -> np.ndarray:
        """The control when the QP failed: the shifted previous plan (hover before any solve); with the
        robust altitude bound, near the ground the recovery the back-off assumes around the shifted
        prediction, and the collective raised where the worst push would take the altitude below the bound."""
        p = self.params
        if self._U is None:
            u = np.full(NU, hover_thrust(p))
        elif self.headroom is not None and self._predicted is not None \
                and self.headroom.near_ground(self._predicted[ALTITUDE], self.min_altitude):
            u = recovery_thrust(z, self._predicted, U[0], self.headroom, p)
        else:
            u = U[0]
        if self.min_altitude is not None:
            push = self.pushes.bound_array[1] if self.pushes.is_push_step(i) else 0.0
            u = altitude_guard(z, u, self.min_altitude, push, p)
        return u

    # ------------------------------------------------------------------ control law
    def __call__(self, z: np.ndarray, i: int) -> np.ndarray:
        """Control for measured state ``z`` at time index ``i`` (always finite, within bounds)."""
        z = np.array(z, dtype=float)
        if z.shape != (NX,):
            raise ValueError(f"z must have shape ({NX},), got {z.shape}")
        if not np.all(np.isfinite(z)):
            raise ValueError(f"z must be finite, got {z}")
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or i < 0:
            raise ValueError(f"i must be a non-negative integer time index, got {i!r}")
        i = int(i)
        t0 = time.perf_counter()
        p = self.params
        x_ref, u_ref = self.reference_window(i)
        if self.lift:
            z[THETA] = self.lift_angle(z[THETA], x_ref[0, THETA])
        if self.recovery_mode is not None:
            error = float(np.hypot(z[0] - x_ref[0, 0], z[ALTITUDE] - x_ref[0, ALTITUDE]))
            limit = self.recovery_mode.leave if self.recovering else self.recovery_mode.enter
            self.recovering = error > limit
        prob = self.problem  # the tracking or the recovery OCP
        X, U, lam, working_set = self._warm_start(z, i, x_ref, u_ref)
        if self.min_altitude is None:
            prob.update(x0=z, x_ref=x_ref, u_ref=u_ref)
        else:
            x_min = altitude_bounds(self.horizon, self.altitude_bound(i))
            prob.update(x0=z, x_ref=x_ref, u_ref=u_ref, x_min=x_min)
            self.qp.update_bounds(prob)
        result = solve_sqp(prob, X, U, self.sqp_options, costate_guess=lam, qp=self.qp, working_set=working_set)
        finite = np.all(np.isfinite(result.controls)) and np.all(np.isfinite(result.states))
        ok = bool(result.status.usable and finite)
        if ok:
            self._X, self._U, self._lam = result.states, result.controls, result.costates
            self._working_set = result.working_set
            self._drift = None if self._shifted is None else result.working_set & ~self._shifted
            u = result.controls[0]
        else:
            u = self._fallback(z, i, U)
            self._X, self._U = X, U
            self._lam = lam if lam is not None else np.zeros((self.horizon + 1, NX))
            self._working_set = working_set
        self._last_i = i
        u = np.clip(np.nan_to_num(u, nan=hover_thrust(p)), p.u_min, p.u_max)
        self.last_result = result
        st = self.stats
        st.solve_time.append(time.perf_counter() - t0)
        st.preparation_time.append(result.preparation_time)
        st.feedback_time.append(result.feedback_time)
        st.sqp_iterations.append(result.iterations)
        st.qp_status.append(result.history[-1].qp_status if result.history else str(result.status))
        st.qp_rows.append(result.history[-1].qp_rows if result.history else 0)
        st.backend_solves.append(sum(h.qp_solves for h in result.history))
        st.kkt_solves.append(sum(h.kkt_solves for h in result.history))
        st.failed.append(not ok)
        st.recovering.append(self.recovering)
        st.cost.append(result.cost)
        soft = ok and self.min_altitude is not None
        st.max_slack.append(float(prob.state_bound_violation(result.states)[:, ALTITUDE].max()) if soft else 0.0)
        return u
