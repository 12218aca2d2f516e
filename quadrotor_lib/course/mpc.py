r"""Real-time MPC that tracks a plan (any feasible state/control trajectory of the quadrotor).

At control step :math:`i`, with measured state :math:`\hat x`, the controller solves

.. math::

    \min_{x, u}\; \sum_{k=0}^{N-1} \|x_k - x^\star_{i+k}\|_{Q}^2 + \|u_k - u^\star_{i+k}\|_{R}^2
        + \|x_N - x^\star_{i+N}\|_{Q_N}^2
        + \rho \sum_{k=1}^{N} \max(0,\; y_{\min} + b_k - p_{y,k})

    \text{s.t.}\; x_0 = \hat x,\; x_{k+1} = F(x_k, u_k),\; u_{\min} \le u_k \le u_{\max},

and applies :math:`u_0` (the receding-horizon control law). The plan
:math:`(x^\star, u^\star)` is an explicit input (e.g. the Part-1 optimum from
:func:`~quadrotor_lib.course.looping.solve_looping`); past its end the reference holds its final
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
ground (:mod:`~quadrotor_lib.course.tightening` gives the derivation and what it guarantees). By default
the controller assumes the course's push bound, at most one push per second, at instants it does not know
(``PushModel.course(known_instants=False)``); ``pushes=PushModel.course()`` tightens only the knots the
course's schedule can hit.
The bound stays soft (exact L1 penalty :math:`\rho`, larger than the multipliers of the hard
problem), so the QP is feasible after any push. A push bound of zero gives the nominal soft
bound.

**Recovery mode** (``recovery_mode``, on by default). The tracking weights weigh the position ten times
the attitude, so that the loop is flown where the plan flies it; far from the reference that cost asks for
tilts whose thrust no longer holds the altitude. While the position error
:math:`\|(p_x, p_y) - (p_x^\star, p_y^\star)\|` exceeds ``RecoveryMode.enter`` the controller tracks with the
attitude weights (of :math:`\theta, \omega`) scaled by ``RecoveryMode.attitude_scale``
(``RecoveryMode.bounded_attitude_scale`` with the altitude bound), until the error is back below
``RecoveryMode.leave`` (hysteresis): attitude first, then position, as a cascaded controller does. It is a
gain schedule without a stability proof of its own, its thresholds chosen on the course vehicle
(``benchmarks/bench_excursions.py`` measures it with and without); re-check it for another vehicle, or pass
``recovery_mode=None``.

The receding-horizon loop (warm start, fallback, statistics) is
:class:`~quadrotor_lib.engine.receding_horizon.RecedingHorizon`'s; this module adds what is the quadrotor's:
the reference (the plan, then a hover), the angle lift, the tightened altitude bound, the recovery
mode, and the fallback the back-off assumes: near the ground the recovery around the shifted
prediction (:func:`~quadrotor_lib.course.tightening.recovery_thrust`), and the collective raised wherever
the worst push would take :math:`p_y` two steps ahead below the bound
(:func:`~quadrotor_lib.course.tightening.altitude_guard`).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import fields, replace

import numpy as np

from ..engine.receding_horizon import MPCStats, RecedingHorizon
from ..engine.solver import OCPQP, SQPResult
from .disturbance import PushModel
from .model import NU, NX, OMEGA, THETA, VX, VY, QuadrotorParams, check_params, hover_thrust
from .mpc_settings import SQP_TIME_BUDGET, MPCSettings, MPCWeights, RecoveryMode
from .plan import Plan
from .quadrotor import ALTITUDE, altitude_bounds, quadrotor_ocp
from .tightening import RecoveryHeadroom, altitude_backoff, altitude_guard, recovery_headroom, recovery_thrust

__all__ = ["SQP_TIME_BUDGET", "MPCController", "MPCSettings", "MPCStats", "MPCWeights", "RecoveryMode"]

_OPTIONS = frozenset(f.name for f in fields(MPCSettings))


class MPCController:
    """The quadrotor's receding-horizon policy, callable as ``controller(z, i) -> u`` by :func:`simulate`.

    Parameters
    ----------
    plan : Plan, SQPResult or (states (T+1, 6), controls (T, 2))
        The trajectory to track, e.g. ``solve_looping()`` (Part 1) or ``solve_looping(min_altitude=0.0)``.
    params : QuadrotorParams, optional
        Model parameters (course values by default).
    settings : MPCSettings, optional
        The controller's settings; keyword ``options`` (any :class:`MPCSettings` field, e.g.
        ``horizon=30, min_altitude=0.0``) replace single fields of it.
    """

    def __init__(self, plan: SQPResult | tuple[np.ndarray, np.ndarray], params: QuadrotorParams | None = None,
                 settings: MPCSettings | None = None, **options) -> None:
        if settings is not None and not isinstance(settings, MPCSettings):
            raise TypeError(f"settings must be an MPCSettings, got {type(settings).__name__}")
        unknown = sorted(set(options) - _OPTIONS)
        if unknown:
            raise TypeError(f"unknown MPCController option(s) {unknown}; the options are {sorted(_OPTIONS)}")
        s = replace(settings or MPCSettings(), **options)
        p = check_params(params)
        self.settings, self.params = s, p
        self.horizon, self.mode, self.min_altitude, self.lift = s.horizon, s.mode, s.min_altitude, s.lift_angle
        self.constraint_horizon = min(s.horizon if s.constraint_horizon is None else s.constraint_horizon, s.horizon)
        self.pushes = s.pushes if s.pushes is not None else PushModel.course(p, known_instants=False)
        self.weights, self.recovery_mode = s.weights, s.recovery_mode
        planned = Plan.of(plan, p)
        if planned.dt != p.dt:
            raise ValueError(f"plan is sampled every {planned.dt} s, the model every {p.dt} s (params.dt)")
        plan_x, plan_u = planned.states, planned.controls
        hover_x = plan_x[-1].copy()
        hover_x[[VX, VY, OMEGA]] = 0.0
        pad = s.horizon + 1
        self.reference_states = np.vstack([plan_x, np.repeat(hover_x[None], pad, axis=0)])
        self.reference_controls = np.vstack([plan_u, np.full((pad, NU), hover_thrust(p))])
        self.plan_length = len(plan_u)
        self._tighten(plan_x, plan_u)
        self.sqp_options = s.solver_options()
        self.core = RecedingHorizon(self._problems(plan_x), self.sqp_options, default_control=np.full(
            NU, hover_thrust(p)), align=self._align, fallback=self._fallback)
        self.recovering = False

    def _tighten(self, plan_x: np.ndarray, plan_u: np.ndarray) -> None:
        """The back-off of the altitude bound and the recovery it assumes (:mod:`~quadrotor_lib.course.tightening`)."""
        p, s = self.params, self.settings
        self.headroom: RecoveryHeadroom | None = None
        if s.min_altitude is not None and not self.pushes.is_zero:  # the plan's headroom near the ground
            self.headroom = recovery_headroom(plan_x, plan_u, s.min_altitude, self.pushes, p, s.horizon)
            self.recovery, self.backoff = float(self.headroom.acceleration[0]), self.headroom.backoff
            if self.pushes.period is not None and self.headroom.recovery_steps > self.pushes.period:
                warnings.warn(f"the recovery from a push takes {self.headroom.recovery_steps} steps, more than the "
                              f"push period ({self.pushes.period}): the altitude bound is not guaranteed", stacklevel=3)
        else:  # hover headroom
            self.recovery = 2.0 * p.u_max / p.mass - p.gravity
            self.backoff = altitude_backoff(self.pushes, p, s.horizon, self.recovery)

    def _problems(self, plan_x: np.ndarray) -> dict:
        """One OCP per weight set (same layout, so the warm start carries over)."""
        p, s, N = self.params, self.settings, self.settings.horizon
        bound = None if s.min_altitude is None else self.altitude_bound(0)
        penalty = s.slack_penalty if s.min_altitude is not None else None

        def problem(w: MPCWeights, name: str):
            return quadrotor_ocp(p, N, plan_x[0], Q=w.Q, R=w.R, Q_terminal=w.terminal_weight(p),
                                 x_ref=self.reference_states[: N + 1], u_ref=self.reference_controls[:N],
                                 min_altitude=bound, state_bound_penalty=penalty, name=name)

        problems = {"tracking": problem(s.weights, "mpc")}
        if s.recovery_mode is not None:
            bounded = s.min_altitude is not None
            problems["recovery"] = problem(s.recovery_mode.weights(s.weights, bounded), "mpc (recovery)")
        return problems

    @property
    def mode_name(self) -> str:
        return "recovery" if self.recovering else "tracking"

    @property
    def problem(self):
        """The OCP solved at the last step (the tracking one before the first step)."""
        return self.core.problems[self.mode_name]

    @property
    def qp(self) -> OCPQP:
        """The QP structure of :attr:`problem`."""
        return self.core.qps[self.mode_name]

    @property
    def push_window(self) -> int:
        """Steps in which a push's velocity change costs altitude: until the back-off :math:`b(n)` stops growing."""
        return int(np.searchsorted(self.backoff, self.backoff[-1])) + 1

    @property
    def stats(self) -> MPCStats:
        return self.core.stats

    @property
    def last_result(self) -> SQPResult | None:
        return self.core.last_result

    def reset(self) -> None:
        """Forget the warm start and the statistics."""
        self.core.reset()
        self.recovering = False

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
        step hits; the first such knot :math:`j` starts the back-off ramp :math:`b(k-j)` (:math:`j = 1` when
        the push instants are unknown: :math:`b` is non-decreasing, so :math:`b(k-1)` covers a push at any knot).
        """
        if self.min_altitude is None:
            raise ValueError("altitude_bound needs min_altitude")
        N = self.horizon
        hit = self.pushes.may_push(i + np.arange(N))  # velocity of knot k = 1..N pushed (or may be)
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

    def _align(self, rows: np.ndarray, z: np.ndarray) -> None:
        """Move the shifted predicted angles to the branch the measurement was lifted to."""
        rows[:, THETA] += self.lift_angle(rows[0, THETA], z[THETA]) - rows[0, THETA]

    def _fallback(self, z: np.ndarray, i: int, U: np.ndarray | None, predicted: np.ndarray | None) -> np.ndarray:
        """The control when the QP failed: the shifted previous plan (hover before any solve); with the
        robust altitude bound, near the ground the recovery the back-off assumes around the shifted
        prediction, and the collective raised where the worst push would take the altitude below the bound."""
        p = self.params
        if U is None:
            u = np.full(NU, hover_thrust(p))
        elif self.headroom is not None and predicted is not None \
                and self.headroom.near_ground(predicted[ALTITUDE], self.min_altitude):
            u = recovery_thrust(z, predicted, U[0], self.headroom, p)
        else:
            u = U[0]
        if self.min_altitude is not None:
            push = self.pushes.bound_array[1] if self.pushes.may_push(i) else 0.0
            u = altitude_guard(z, u, self.min_altitude, push, p)
        return u

    def __call__(self, z: np.ndarray, i: int) -> np.ndarray:
        """Control for measured state ``z`` at time index ``i`` (always finite, within bounds)."""
        started = time.perf_counter()  # the step's time counts from here (MPCStats.time_breakdown)
        z = np.array(z, dtype=float)
        if z.shape != (NX,):
            raise ValueError(f"z must have shape ({NX},), got {z.shape}")
        if not np.all(np.isfinite(z)):
            raise ValueError(f"z must be finite, got {z}")
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or i < 0:
            raise ValueError(f"i must be a non-negative integer time index, got {i!r}")
        i = int(i)
        x_ref, u_ref = self.reference_window(i)
        if self.lift:
            z[THETA] = self.lift_angle(z[THETA], x_ref[0, THETA])
        if self.recovery_mode is not None:
            self.recovering = self.recovery_mode.next(z, x_ref[0], self.recovering)
        x_min = None if self.min_altitude is None else altitude_bounds(self.horizon, self.altitude_bound(i))
        return self.core.step(z, i, x_ref, u_ref, mode=self.mode_name, x_min=x_min, started=started)
