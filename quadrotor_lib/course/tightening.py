r"""Constraint tightening of the MPC's altitude bound against bounded pushes (the robust Bonus).

A push :math:`w = (w_{v_x}, w_{v_y}, w_\omega)`, :math:`|w_j| \le \bar w_j`
(:class:`~quadrotor_lib.course.disturbance.PushModel`), is added to the velocities right after an
Euler step; :math:`w_{v_x}` does not reach the altitude. Let :math:`e = x - \bar x` be the
deviation from the prediction :math:`(\bar x, \bar u)` made before the push. The thrust first
answers one step later, so :math:`p_y` moves by :math:`\Delta t\,\bar w_{v_y}` before it can.
The back-off :math:`b(m)` bounds the altitude deviation :math:`m` steps after the push under
this recovery, on top of :math:`\bar u`, with :math:`\delta u_{1,2} = (c \pm d)/2`:

- **rotation**: a differential :math:`|d| = D` stops :math:`e_\omega` at :math:`\alpha = rD/I`,
  in :math:`L = \lceil \bar w_\omega / (\Delta t\,\alpha) \rceil` steps; the attitude error after
  :math:`l` steps is at most :math:`\varepsilon(l) = \Delta t \sum_{i<l} \max(0, \bar w_\omega - i\,\Delta t\,\alpha)`;
- **altitude**: the largest collective that keeps both rotors within their bounds with that
  differential, :math:`c_k = 2(u_{\max} - \max_j \bar u_{j,k}) - d_l` (:math:`d_l = D` for
  :math:`l < L`, then 0), adds at the worst attitude
  :math:`\tilde\theta_{k,l} = \min(\pi, |\bar\theta_k| + \varepsilon(l))` (:math:`\bar\theta_k` wrapped
  to :math:`[-\pi, \pi]`) at least

.. math::

    a_r(l) = \min_{k \in \mathcal K} \bigl(c_k \cos\tilde\theta_{k,l}
        - (\bar u_{1,k} + \bar u_{2,k})(\cos\bar\theta_k - \cos\tilde\theta_{k,l})\bigr) / m,

  over the plan knots :math:`\mathcal K` below :math:`y_{\min} + 2\,b(N)` (a fixed point). The
  velocity error after :math:`l` corrective steps is then at most
  :math:`\max(0, \bar w_{v_y} - \Delta t \sum_{i<l} a_r(i))`, and

.. math::

    b(m) = \Delta t \sum_{l=0}^{m-1} \max\Bigl(0,\; \bar w_{v_y} - \Delta t \sum_{i<l} a_r(i)\Bigr).

:math:`D` is the value of a grid in :math:`(0, \min_{k \in \mathcal K}(u_{\max} - \max_j \bar u_{j,k}
+ \min_j \bar u_{j,k} - u_{\min})]` (both rotors stay in bounds) with the smallest :math:`b(N)` among
those whose recovery (rate stopped; velocity cancelled and :math:`b(N)` climbed back at
:math:`\min_l a_r(l)`) ends within the push period. Knot :math:`k` of a prediction gets
:math:`b_k = b(k - j)`, :math:`j` the first knot a push can hit, :math:`b_k = 0` before it. When the
controller does not know the instants (``PushModel(known_instants=False)``: at most one push per period,
at any phase), :math:`j = 1` at every step: :math:`b` is non-decreasing, so :math:`b(k - 1)` bounds the
deviation of a push at any knot :math:`j \ge 1`, and the recovery ending within the period is what makes
one push at a time the only case.

**What it guarantees.** On the Euler model, with at most one push per period (at the instants the
controller assumes: the schedule, or any instant with ``known_instants=False``), the recovery
:func:`recovery_thrust` keeps every pushed trajectory within :math:`b(m)` of the prediction at
the knots near the ground (``tests/test_mpc.py`` checks every corner of the push box from every
such knot of the Bonus plan). So after a push the previous prediction plus this recovery meets
the tightened bound: the MPC's QP has a zero-slack solution, which an exact penalty
(:math:`\rho` above the QP's multipliers) selects, and the closed loop stays above
:math:`y_{\min}`, as long as the MPC's prediction near the ground has the plan's headroom and attitude, from
which :math:`a_r` is read (an assumption the closed-loop studies test, not a theorem: a flight thrown far off the
plan can break it). The same law is the controller's fallback when a QP fails. It does not hold
for pushes above the bound, two pushes within one recovery, or a model error.

References: constraint tightening for robust MPC (Chisci, Rossiter and Zappa 2001; Mayne,
Seron and Raković 2005), with the error bounded by a recovery at the thrust limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .disturbance import PushModel
from .model import NU, OMEGA, PY, THETA, VY, QuadrotorParams, check_params

__all__ = ["RecoveryHeadroom", "altitude_backoff", "altitude_guard", "error_ramp", "recovery_headroom",
           "recovery_thrust"]

#: Candidate differentials :math:`D`, as fractions of the largest one the plan leaves.
_DIFFERENTIAL_GRID = np.linspace(0.0, 1.0, 21)


def error_ramp(bound: float, rate: float, dt: float, steps: int) -> np.ndarray:
    r"""The integrated error :math:`\Delta t \sum_{l<m} \max(0, \bar w - l\,\Delta t\,a)`, :math:`m = 0..` ``steps``.

    The position (or angle) deviation :math:`m` steps after a velocity (or rate) error
    ``bound`` that is cancelled at the constant rate ``rate`` from the second step on.
    """
    velocity_error = np.maximum(0.0, bound - np.arange(steps) * dt * max(rate, 0.0))
    return np.concatenate([[0.0], dt * np.cumsum(velocity_error)])


def altitude_backoff(
    pushes: PushModel, params: QuadrotorParams | None = None, steps: int = 50, recovery: float | None = None
) -> np.ndarray:
    """Back-off :math:`b(m)`, :math:`m = 0, \\dots,` ``steps``, of the altitude bound ``m`` steps after a push.

    ``recovery`` is :math:`a_r` (default: the hover's, :math:`2 u_{\\max}/m - g`); see the module docstring.
    """
    p = check_params(params)
    a_r = 2.0 * p.u_max / p.mass - p.gravity if recovery is None else float(recovery)
    if pushes.bound_array[1] > 0 and a_r <= 0:
        raise ValueError("the thrust cannot accelerate the quadrotor upwards: no back-off keeps the altitude")
    return error_ramp(pushes.bound_array[1], a_r, p.dt, steps)


@dataclass(frozen=True)
class RecoveryHeadroom:
    """The recovery the back-off assumes (module docstring).

    Attributes
    ----------
    backoff : ndarray, shape (N+1,)
        :math:`b(m)`, :math:`m = 0..N` (m).
    acceleration : ndarray, shape (N,)
        :math:`a_r(l)` (m/s²), upward on top of the plan's at the worst attitude, in recovery step :math:`l`.
    differential : float
        :math:`D` (N), the differential thrust that cancels the pushed rate.
    attitude_error : float
        :math:`\\varepsilon` (rad), the largest attitude deviation while it does.
    recovery_steps : int
        Steps to cancel the pushed velocity and climb back :math:`b(N)` at the smallest :math:`a_r`;
        the guarantee needs them within the push period.
    """

    backoff: np.ndarray
    acceleration: np.ndarray
    differential: float
    attitude_error: float
    recovery_steps: int

    def near_ground(self, altitude: np.ndarray, min_altitude: float) -> np.ndarray:
        """Where the back-off is derived and the recovery flown: altitudes below :math:`y_{\\min} + 2\\,b(N)`."""
        return np.asarray(altitude) < min_altitude + 2.0 * self.backoff[-1]


def _vertical_headroom(theta, thrust, params: QuadrotorParams, differential: float, attitude_error: float):
    """:math:`a_{r,k}` at the plan's knots (module docstring), lowest over both torque directions."""
    p = params
    theta = np.abs(np.mod(theta + np.pi, 2 * np.pi) - np.pi)
    worst = np.minimum(np.pi, theta + attitude_error)
    collective = 2.0 * (p.u_max - thrust.max(axis=1)) - differential
    total = thrust.sum(axis=1)
    return (collective * np.cos(worst) - total * (np.cos(theta) - np.cos(worst))) / p.mass


def _recovery(theta, thrust, params: QuadrotorParams, bound: np.ndarray, differential: float, steps: int):
    """The recovery with differential :math:`D` at these knots, or None where it cannot hold the altitude."""
    p = params
    hover = 2.0 * p.u_max / p.mass - p.gravity
    alpha = p.arm * differential / p.inertia
    if bound[2] > 0 and alpha <= 0:
        return None  # no torque left: the pushed rotation is never stopped
    turning = int(np.ceil(bound[2] / (p.dt * alpha))) if bound[2] > 0 else 0
    attitude = error_ramp(bound[2], alpha, p.dt, steps)  # epsilon(l), constant once the rate is cancelled
    accel = np.full(steps, hover)  # a_r(l): the differential is spent until the rate is cancelled
    if len(theta):
        d = np.where(np.arange(steps) < turning, differential, 0.0)[:, None]
        accel = np.minimum(hover, _vertical_headroom(theta[None], thrust, p, d, attitude[:steps, None]).min(axis=1))
    velocity = np.maximum(0.0, bound[1] - p.dt * np.concatenate([[0.0], np.cumsum(accel[:-1])]))
    if np.any(accel <= 0):
        return None
    backoff = np.concatenate([[0.0], p.dt * np.cumsum(velocity)])
    cancel = int(np.searchsorted(backoff, backoff[-1]))  # b(m) is constant once the velocity is cancelled
    climb = int(np.ceil(2.0 * np.sqrt(backoff[-1] / accel.min()) / p.dt))
    return RecoveryHeadroom(backoff, accel, float(differential), float(attitude[-1]), max(cancel + climb, turning))


def recovery_headroom(
    plan_x: np.ndarray, plan_u: np.ndarray, min_altitude: float, pushes: PushModel,
    params: QuadrotorParams | None = None, steps: int = 50,
) -> RecoveryHeadroom:
    """The recovery of the module docstring for the plan ``(plan_x, plan_u)`` and ``pushes``.

    Raises
    ------
    ValueError
        If no differential of the grid cancels the push near the ground.
    """
    p = check_params(params)
    w = pushes.bound_array
    theta, thrust, altitude = plan_x[:-1, THETA], plan_u, plan_x[:-1, PY]
    hover = 2.0 * p.u_max / p.mass - p.gravity
    near = altitude < min_altitude + 2.0 * error_ramp(w[1], hover, p.dt, steps)[-1]
    for _ in range(20):  # the knots near the ground depend on b
        th, u = theta[near], thrust[near]
        room = float((p.u_max - u.max(axis=1) + u.min(axis=1) - p.u_min).min()) if near.any() else p.u_max - p.u_min
        trials = [_recovery(th, u, p, w, d, steps) for d in max(room, 0.0) * _DIFFERENTIAL_GRID[1:]]
        trials = [r for r in trials if r is not None]
        if not trials:
            raise ValueError("the plan leaves no thrust near the ground to cancel the pushes: no back-off keeps "
                             "the altitude")
        in_time = [r for r in trials if pushes.period is None or r.recovery_steps <= pushes.period]
        best = min(in_time or trials, key=lambda r: r.backoff[-1])
        grown = best.near_ground(altitude, min_altitude)
        if np.array_equal(grown, near):
            break
        near = grown
    return best


def recovery_thrust(
    z: np.ndarray, x_pred: np.ndarray, u_pred: np.ndarray, headroom: RecoveryHeadroom,
    params: QuadrotorParams | None = None,
) -> np.ndarray:
    r"""The recovery of the module docstring at state ``z``, around the prediction ``(x_pred, u_pred)``.

    On top of the predicted thrusts :math:`\bar u`, a differential :math:`|d| \le D` stops the
    rotation deviation :math:`(e_\theta, e_\omega)` and a collective :math:`c \ge 0`, at most what
    keeps both rotors within :math:`u_{\max}` with that differential, cancels the vertical
    deviation :math:`(e_{p_y}, e_{v_y})`; each is a dead-beat law saturated at those limits.
    Always finite and within the thrust bounds.
    """
    p = check_params(params)
    e = np.asarray(z, dtype=float) - np.asarray(x_pred, dtype=float)
    u_pred = np.asarray(u_pred, dtype=float).reshape(NU)
    e_theta = np.mod(e[THETA] + np.pi, 2 * np.pi) - np.pi
    d = -p.inertia / (p.arm * p.dt) * (e[OMEGA] + e_theta / (2 * p.dt))
    d = float(np.clip(d, -headroom.differential, headroom.differential))
    vertical = -(e[VY] + e[PY] / (3 * p.dt)) / p.dt  # velocity and position error, removed in a few steps
    cos_theta = float(np.cos(z[THETA]))
    c = p.mass * vertical / cos_theta if cos_theta > 0.1 else 0.0  # thrust lifts only while upright enough
    c_max = min(2 * (p.u_max - u_pred[0]) - d, 2 * (p.u_max - u_pred[1]) + d)
    c = float(np.clip(c, 0.0, max(c_max, 0.0)))
    u = u_pred + 0.5 * np.array([c + d, c - d])
    return np.clip(np.nan_to_num(u, nan=0.5 * (p.u_min + p.u_max)), p.u_min, p.u_max)


def altitude_guard(z: np.ndarray, u: np.ndarray, min_altitude: float, push: float,
                   params: QuadrotorParams | None = None) -> np.ndarray:
    r"""``u`` with the collective raised, keeping the differential, so that :math:`p_y` two steps ahead
    stays at or above ``min_altitude`` after a push of ``push`` (m/s) down on :math:`v_y`.

    :math:`p_{y,2} = p_y + 2\Delta t\,v_y + \Delta t^2 ((u_1 + u_2)\cos\theta/m - g) - \Delta t\,w`
    is the first altitude the thrust of this step reaches; where the body is not upright
    (:math:`\cos\theta \le 0.1`), or the thrust bounds do not allow it, ``u`` is returned clipped.
    """
    p = check_params(params)
    u = np.asarray(u, dtype=float).reshape(NU)
    cos_theta = float(np.cos(z[THETA]))
    if cos_theta > 0.1:
        needed = ((min_altitude - z[PY] - 2 * p.dt * z[VY] + p.dt * push) / p.dt**2 + p.gravity) * p.mass / cos_theta
        raise_by = max(0.0, needed - float(u.sum()))
        u = u + 0.5 * min(raise_by, 2 * (p.u_max - float(u.max())))
    return np.clip(u, p.u_min, p.u_max)
