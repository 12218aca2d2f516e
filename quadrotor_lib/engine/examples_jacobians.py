r"""Example systems with Jacobians only (complex steps): the acrobot, the unicycle and the Van der Pol oscillator.

Re-exported by :mod:`~quadrotor_lib.engine.examples`. The acrobot swings up by its elbow torque, the unicycle changes
lanes under a speed limit and the lane's edge (state bounds active on many knots), and the driven Van der Pol
oscillator comes to rest under a hard bound that the rollout of zero controls violates (its first QP is
infeasible: the elastic phase of :mod:`~quadrotor_lib.engine.solver.sqp.elastic`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .ocp import JacobianFn, OptimalControlProblem

__all__ = ["acrobot", "acrobot_dynamics", "acrobot_rates", "complex_step_jacobians", "unicycle", "unicycle_dynamics",
           "van_der_pol", "van_der_pol_dynamics", "van_der_pol_rates"]


def complex_step_jacobians(step: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> JacobianFn:
    r"""``(A, B)`` of an Euler step ``step(X, U)`` by complex steps, :math:`\partial F/\partial v_j =
    \mathrm{Im}\,F(v + i h e_j)/h` with :math:`h = 10^{-20}`: exact to rounding, one vectorized call."""
    def jacobians(X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, nx, nu = X.shape[0], X.shape[1], U.shape[1]
        V = np.concatenate([X, U], axis=1).astype(complex)
        V = np.repeat(V[:, None, :], nx + nu, axis=1) + 1e-20j * np.eye(nx + nu)
        F = step(V[..., :nx].reshape(-1, nx), V[..., nx:].reshape(-1, nu)).reshape(n, nx + nu, nx)
        J = np.swapaxes(F.imag / 1e-20, 1, 2)
        return J[:, :, :nx].copy(), J[:, :, nx:].copy()
    return jacobians


AC_DT, AC_N, AC_GRAV, AC_TMAX = 0.05, 80, 9.81, 10.0
AC_M, AC_L, AC_LC, AC_I = 1.0, 1.0, 0.5, 1.0 / 3.0  # both links alike (Tedrake, Underactuated, ch. 3)


def acrobot_rates(q1, q2, d1, d2, tau, *, sin, cos):
    """Accelerations of the acrobot (elbow torque ``tau``, ``q1 = 0`` hanging down)."""
    m, l1, lc, i_ = AC_M, AC_L, AC_LC, AC_I
    c2, s2 = cos(q2), sin(q2)
    m11 = 2 * i_ + m * l1**2 + 2 * m * l1 * lc * c2
    m12 = i_ + m * l1 * lc * c2
    h1 = -2 * m * l1 * lc * s2 * d1 * d2 - m * l1 * lc * s2 * d2**2
    h2 = m * l1 * lc * s2 * d1**2
    g1 = -m * AC_GRAV * lc * sin(q1) - m * AC_GRAV * (l1 * sin(q1) + lc * sin(q1 + q2))
    g2 = -m * AC_GRAV * lc * sin(q1 + q2)
    r1, r2 = g1 - h1, g2 - h2 + tau
    det = m11 * i_ - m12**2
    return (i_ * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


def acrobot_dynamics(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    r"""Euler step of the acrobot, state :math:`(q_1, q_2, \dot q_1, \dot q_2)`, rows of ``X`` and ``U``."""
    a1, a2 = acrobot_rates(X[:, 0], X[:, 1], X[:, 2], X[:, 3], U[:, 0], sin=np.sin, cos=np.cos)
    return X + AC_DT * np.stack([X[:, 2], X[:, 3], a1, a2], axis=1)


def acrobot(**overrides) -> OptimalControlProblem:
    """Acrobot swing-up from hanging to upright, elbow torque :math:`|\tau| \\le 10`; Jacobians only."""
    data = dict(
        horizon=AC_N, x0=np.zeros(4), dynamics=acrobot_dynamics,
        dynamics_jacobians=complex_step_jacobians(acrobot_dynamics), Q=np.diag([1.0, 1.0, 0.1, 0.1]),
        R=np.array([[0.01]]), Q_terminal=np.diag([1000.0, 1000.0, 100.0, 100.0]),
        x_ref=np.array([np.pi, 0.0, 0.0, 0.0]), u_ref=np.zeros(1), u_min=[-AC_TMAX], u_max=[AC_TMAX], name="acrobot",
    )
    data.update(overrides)
    return OptimalControlProblem(**data)


UC_DT, UC_N, UC_VMAX, UC_YMAX = 0.1, 60, 1.2, 1.0


def unicycle_dynamics(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    r"""Euler step of the unicycle, state :math:`(p_x, p_y, \psi, v)`, controls :math:`(a, \omega)`."""
    v, psi = X[:, 3], X[:, 2]
    return X + UC_DT * np.stack([v * np.cos(psi), v * np.sin(psi), U[:, 1], U[:, 0]], axis=1)


def unicycle(**overrides) -> OptimalControlProblem:
    r"""A lane change of 1 m over 5 m in 6 s under a speed limit :math:`v \le 1.2` and the lane's edge
    :math:`p_y \le 1` (state bounds active on many knots), :math:`|a| \le 2`, :math:`|\omega| \le 1`;
    Jacobians only."""
    N = overrides.pop("horizon", UC_N)
    x_max = np.tile([np.inf, UC_YMAX, np.inf, UC_VMAX], (N + 1, 1))
    x_min = np.tile([-np.inf, -0.2, -np.inf, -0.1], (N + 1, 1))
    data = dict(
        horizon=N, x0=np.zeros(4), dynamics=unicycle_dynamics,
        dynamics_jacobians=complex_step_jacobians(unicycle_dynamics), Q=np.diag([1.0, 1.0, 0.1, 0.01]),
        R=np.diag([0.01, 0.01]), Q_terminal=np.diag([100.0, 100.0, 10.0, 10.0]),
        x_ref=np.array([5.0, UC_YMAX, 0.0, 0.0]), u_ref=np.zeros(2), u_min=[-2.0, -1.0], u_max=[2.0, 1.0],
        x_min=x_min, x_max=x_max, name="unicycle",
    )
    data.update(overrides)
    return OptimalControlProblem(**data)


VDP_DT, VDP_N, VDP_UMAX = 0.05, 80, 0.75


def van_der_pol_rates(x1: Any, x2: Any, u: Any) -> tuple[Any, Any]:
    r"""Van der Pol oscillator (:math:`\mu = 1`) driven by ``u``: :math:`(\dot x_1, \dot x_2)`."""
    return x2, (1.0 - x1**2) * x2 - x1 + u


def van_der_pol_dynamics(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Euler step of the driven Van der Pol oscillator, rows of ``X`` (n, 2) and ``U`` (n, 1)."""
    return X + VDP_DT * np.stack(van_der_pol_rates(X[:, 0], X[:, 1], U[:, 0]), axis=1)


def van_der_pol(x2_min: float = -0.6, **overrides) -> OptimalControlProblem:
    r"""The Van der Pol oscillator brought to rest from :math:`(1, 0.5)` with :math:`|u| \le 0.75` and the hard
    bound :math:`x_2 \ge` ``x2_min``, which the rollout of zero controls violates (its first QP is infeasible);
    Jacobians only; closer to zero, ``x2_min`` makes the problem infeasible (the second case of
    ``benchmarks/bench_sqp_elastic.py``)."""
    N = overrides.pop("horizon", VDP_N)
    data = dict(
        horizon=N, x0=np.array([1.0, 0.5]), dynamics=van_der_pol_dynamics,
        dynamics_jacobians=complex_step_jacobians(van_der_pol_dynamics), Q=np.eye(2), R=np.array([[0.1]]),
        Q_terminal=10.0 * np.eye(2), x_ref=np.zeros(2), u_ref=np.zeros(1), u_min=[-VDP_UMAX], u_max=[VDP_UMAX],
        x_min=np.tile([-np.inf, x2_min], (N + 1, 1)), name="van der Pol",
    )
    data.update(overrides)
    return OptimalControlProblem(**data)
