r"""Constraint tightening of the MPC's altitude bound against bounded pushes (the robust Bonus).

Pushes :math:`w` with :math:`|w_{v_y}| \le \bar w`
(the :class:`~quadrotor_lib.disturbance.PushModel`) are added to the velocity right after
the Euler step. The position one step ahead, :math:`p_{y,1} = p_y + \Delta t\, v_y`, is fixed
by the measured state; the next one, :math:`p_{y,2} = p_{y,1} + \Delta t (v_{y,1} + w)`, is the
first the thrust can act on, but a push on :math:`v_{y,1}` moves it by up to
:math:`\Delta t\,\bar w` before any thrust can answer. So every knot that a push can reach is
tightened (back-off) by the worst deviation the push causes before the controller has
cancelled it. If the controller can add an upward acceleration :math:`a_r` on top of the
plan's, the velocity error after :math:`l` corrective steps is
:math:`\max(0, \bar w - l\,\Delta t\, a_r)`, so the position error :math:`m` steps after the
push is

.. math::

    b(m) = \Delta t \sum_{l=0}^{m-1} \max(0,\; \bar w - l\,\Delta t\, a_r),

non-decreasing in :math:`m` and constant once the push is cancelled. Knot :math:`k` gets
:math:`b_k = b(k - j)`, where :math:`j` is the first knot whose velocity a push can hit
(from the push schedule; every knot when it is unknown), and :math:`b_k = 0` before it.

The headroom :math:`a_r` is read off the plan where the bound can bite: keeping the plan's
torque, the stronger rotor can rise to :math:`u_{\max}` and the other by as much, so at plan
knot :math:`k` the extra upward acceleration is
:math:`a_{r,k} = 2(u_{\max} - \max(u^\star_{1,k}, u^\star_{2,k}))\cos\theta^\star_k / m`, and
:math:`a_r` is its minimum over the knots where the plan flies below :math:`y_{\min} + 2\,b(N)`
(a fixed point, found in a few passes). In hover :math:`a_r = 2u_{\max}/m - g = 30.2` m/s²
cancels a course push (:math:`\bar w = 1` m/s) in one step and :math:`b = \Delta t\,\bar w =` 4 cm;
where the Bonus plan leaves the loop near the ground, decelerating its descent with one rotor
near its limit, :math:`a_r` is a third of that and the ramp :math:`b(m)` rises to about twice
:math:`\Delta t\,\bar w` (``MPCController.recovery`` and ``.backoff`` hold the values). It is the
smallest margin of this form that works: :math:`b(1)` is the displacement no thrust can
prevent, and :math:`b(m)` is what the fastest recovery the plan leaves room for cannot undo.

References: the tightening follows the constraint-tightening approach of robust MPC
(Chisci, Rossiter and Zappa 2001; Mayne, Seron and Raković 2005), with the error
propagated by the fastest recovery the thrust bounds allow instead of a linear feedback.
"""

from __future__ import annotations

import numpy as np

from .disturbance import PushModel
from .model import QuadrotorParams, check_params
from .quadrotor import ALTITUDE, THETA

__all__ = ["altitude_backoff", "recovery_acceleration"]

def altitude_backoff(
    pushes: PushModel, params: QuadrotorParams | None = None, steps: int = 50, recovery: float | None = None
) -> np.ndarray:
    """Back-off :math:`b(m)`, :math:`m = 0, \\dots,` ``steps``, of the altitude bound ``m`` steps after a push.

    See the module docstring: :math:`b(0) = 0` and
    :math:`b(m) = \\Delta t \\sum_{l<m} \\max(0, \\bar w - l \\Delta t a_r)`, with :math:`\\bar w` the
    push bound on :math:`v_y` and :math:`a_r` = ``recovery`` (default: hover, :math:`2 u_{\\max}/m - g`).
    """
    p = check_params(params)
    w = pushes.bound_array[1]
    a_r = 2.0 * p.u_max / p.mass - p.gravity if recovery is None else float(recovery)
    if w > 0 and a_r <= 0:
        raise ValueError("the thrust cannot accelerate the quadrotor upwards: no back-off keeps the altitude")
    velocity_error = np.maximum(0.0, w - np.arange(steps) * p.dt * max(a_r, 0.0))
    return np.concatenate([[0.0], p.dt * np.cumsum(velocity_error)])


def recovery_acceleration(
    plan_x: np.ndarray, plan_u: np.ndarray, min_altitude: float, pushes: PushModel,
    params: QuadrotorParams | None = None, steps: int = 50,
) -> float:
    """Upward headroom :math:`a_r` of the plan where the altitude bound can bite (module docstring).

    :math:`a_{r,k} = 2(u_{\\max} - \\max_j u^\\star_{j,k})\\cos\\theta^\\star_k/m`, minimized over the knots
    below :math:`y_{\\min} + 2 b(N)`, iterated to a fixed point (the set grows with :math:`b`).
    """
    p = check_params(params)
    hover = 2.0 * p.u_max / p.mass - p.gravity
    headroom = 2.0 * (p.u_max - plan_u.max(axis=1)) * np.cos(plan_x[:-1, THETA]) / p.mass
    a_r = hover
    for _ in range(10):
        reach = min_altitude + 2.0 * altitude_backoff(pushes, p, steps, a_r)[-1]
        near = plan_x[:-1, ALTITUDE] < reach
        new = min(hover, float(headroom[near].min())) if near.any() else hover
        if new == a_r:
            break
        a_r = new
    return max(a_r, 1e-3 * hover)
