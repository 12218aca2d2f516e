r"""Example systems for the generic solver and the receding-horizon core (not the quadrotor).

Used by the tests and by ``benchmarks/bench_sqp.py``; each builder returns an
:class:`~quadrotor_lib.engine.ocp.OptimalControlProblem` with NumPy dynamics and Jacobians, and
:func:`casadi_dynamics` a CasADi copy of the dynamics for IPOPT. The pendulum and the cart-pole
also have a hand-written Hessian of :math:`\lambda^\top F`; the systems with complex-step Jacobians only
(acrobot, unicycle, Van der Pol) live in :mod:`~quadrotor_lib.engine.examples_jacobians` and are re-exported here.

* **Damped pendulum swing-up** (:math:`n_x = 2, n_u = 1`): :math:`\theta_{k+1} = \theta_k
  + h\omega_k`, :math:`\omega_{k+1} = \omega_k + h(-g\sin\theta_k - c\,\omega_k + u_k)`,
  :math:`|u| \le 3`, from rest hanging down to upright.
* **Cart-pole swing-up** (:math:`n_x = 4, n_u = 1`, state :math:`(p, \theta, v, \omega)`,
  point mass :math:`m_p` on a massless pole of length :math:`l`, :math:`\theta = 0`
  hanging; Tedrake, *Underactuated Robotics*, ch. 3), explicit Euler,

  .. math::

      \ddot p = \frac{F + m_p \sin\theta\,(l\omega^2 + g\cos\theta)}{m_c + m_p\sin^2\theta},\qquad
      \ddot\theta = \frac{-F\cos\theta - m_p l\omega^2\cos\theta\sin\theta - (m_c + m_p) g\sin\theta}
                         {l\,(m_c + m_p\sin^2\theta)},

  with the force bound :math:`|F| \le F_{\max}` and the track bound :math:`|p| \le p_{\max}`
  (hard state bounds), a heavy terminal weight, from rest hanging down to upright.
"""

from __future__ import annotations

import numpy as np

from .examples_jacobians import (
    AC_DT,
    UC_DT,
    VDP_DT,
    acrobot,
    acrobot_dynamics,
    acrobot_rates,
    complex_step_jacobians,
    unicycle,
    unicycle_dynamics,
    van_der_pol,
    van_der_pol_dynamics,
    van_der_pol_rates,
)
from .ocp import OptimalControlProblem

__all__ = [
    "pendulum",
    "pendulum_dynamics",
    "pendulum_jacobians",
    "pendulum_hessian",
    "cartpole",
    "cartpole_dynamics",
    "cartpole_jacobians",
    "cartpole_hessian",
    "acrobot",
    "acrobot_dynamics",
    "unicycle",
    "unicycle_dynamics",
    "van_der_pol",
    "van_der_pol_dynamics",
    "complex_step_jacobians",
    "casadi_dynamics",
]

# --------------------------------------------------------------------------- pendulum

PD_DT, PD_N, PD_GRAV, PD_DAMP, PD_UMAX = 0.05, 80, 9.81, 0.1, 3.0


def pendulum_dynamics(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Euler step of the damped pendulum, rows of ``X`` (n, 2) and ``U`` (n, 1)."""
    th, om = X[:, 0], X[:, 1]
    return np.stack([th + PD_DT * om, om + PD_DT * (-PD_GRAV * np.sin(th) - PD_DAMP * om + U[:, 0])], axis=1)


def pendulum_jacobians(X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of :func:`pendulum_dynamics`, shapes (n, 2, 2) and (n, 2, 1)."""
    n = len(X)
    A = np.zeros((n, 2, 2))
    A[:, 0, 0] = 1.0
    A[:, 0, 1] = PD_DT
    A[:, 1, 0] = -PD_DT * PD_GRAV * np.cos(X[:, 0])
    A[:, 1, 1] = 1.0 - PD_DT * PD_DAMP
    B = np.zeros((n, 2, 1))
    B[:, 1, 0] = PD_DT
    return A, B


def pendulum_hessian(X: np.ndarray, U: np.ndarray, L: np.ndarray) -> np.ndarray:
    """:math:`\\nabla^2_{(x,u)} (L_k^\\top F)`, shape (n, 3, 3)."""
    H = np.zeros((len(X), 3, 3))
    H[:, 0, 0] = L[:, 1] * PD_DT * PD_GRAV * np.sin(X[:, 0])
    return H


def pendulum(jacobians_only: bool = False, **overrides) -> OptimalControlProblem:
    """The pendulum swing-up OCP; ``jacobians_only`` leaves out ``dynamics_hessian``."""
    data = dict(
        horizon=PD_N, x0=np.zeros(2), dynamics=pendulum_dynamics, dynamics_jacobians=pendulum_jacobians,
        dynamics_hessian=None if jacobians_only else pendulum_hessian, Q=np.diag([0.1, 0.01]),
        R=np.array([[0.01]]), Q_terminal=np.diag([1000.0, 100.0]), x_ref=np.array([np.pi, 0.0]),
        u_ref=np.zeros(1), u_min=[-PD_UMAX], u_max=[PD_UMAX], name="pendulum",
    )
    data.update(overrides)
    return OptimalControlProblem(**data)


# --------------------------------------------------------------------------- cart-pole

CP_DT, CP_N, CP_GRAV = 0.05, 80, 9.81
CP_MC, CP_MP, CP_L = 1.0, 0.3, 0.5
CP_FMAX, CP_PMAX = 8.0, 0.8


def _quotient(N, Ni, Nij, D, Di, Dij):
    """Value, gradient and Hessian of :math:`N/D` from those of :math:`N` and :math:`D` (the
    derivatives that are None are not computed)."""
    q = N / D
    if Ni is None:
        return q, None, None
    qi = (Ni - q[:, None] * Di) / D[:, None]
    if Nij is None:
        return q, qi, None
    qij = (Nij - qi[:, :, None] * Di[:, None, :] - Di[:, :, None] * qi[:, None, :] - q[:, None, None] * Dij)
    return q, qi, qij / D[:, None, None]


def _cartpole_accelerations(X: np.ndarray, U: np.ndarray, order: int = 2):
    r"""Accelerations :math:`(\ddot p, \ddot\theta)` with, up to ``order``, their gradients and Hessians
    in :math:`(\theta, \omega, F)` (they depend on nothing else); a derivative above ``order`` is None."""
    th, om, F = X[:, 1], X[:, 3], U[:, 0]
    s, c = np.sin(th), np.cos(th)
    n = len(X)
    mp, mc, lp, g = CP_MP, CP_MC, CP_L, CP_GRAV
    om2 = om**2
    D = mc + mp * s**2
    Na = F + mp * lp * om2 * s + mp * g * s * c  # numerator of the cart acceleration
    Nb = (-F * c - mp * lp * om2 * c * s - (mc + mp) * g * s) / lp  # of the pole's, divided by l
    Di = Nai = Nbi = Dij = Naij = Nbij = None
    if order >= 1:
        c2s2 = c**2 - s**2
        Di = np.zeros((n, 3))
        Di[:, 0] = 2 * mp * s * c
        Nai = np.stack([mp * lp * om2 * c + mp * g * c2s2, 2 * mp * lp * om * s, np.ones(n)], axis=1)
        Nbi = np.stack([F * s - mp * lp * om2 * c2s2 - (mc + mp) * g * c, -2 * mp * lp * om * c * s, -c],
                       axis=1) / lp
    if order >= 2:
        Dij = np.zeros((n, 3, 3))
        Dij[:, 0, 0] = 2 * mp * c2s2
        Naij = np.zeros((n, 3, 3))
        Naij[:, 0, 0] = -mp * lp * om2 * s - 4 * mp * g * s * c
        Naij[:, 0, 1] = Naij[:, 1, 0] = 2 * mp * lp * om * c
        Naij[:, 1, 1] = 2 * mp * lp * s
        Nbij = np.zeros((n, 3, 3))
        Nbij[:, 0, 0] = F * c + 4 * mp * lp * om2 * s * c + (mc + mp) * g * s
        Nbij[:, 0, 1] = Nbij[:, 1, 0] = -2 * mp * lp * om * c2s2
        Nbij[:, 1, 1] = -2 * mp * lp * c * s
        Nbij[:, 0, 2] = Nbij[:, 2, 0] = s
        Nbij /= lp
    return _quotient(Na, Nai, Naij, D, Di, Dij), _quotient(Nb, Nbi, Nbij, D, Di, Dij)


def cartpole_dynamics(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Euler step of the cart-pole, rows of ``X`` (n, 4) and ``U`` (n, 1)."""
    (a, _, _), (b, _, _) = _cartpole_accelerations(X, U, order=0)
    return X + CP_DT * np.stack([X[:, 2], X[:, 3], a, b], axis=1)


_CP_VARS = (1, 3, 4)  # (theta, omega, F) in the stage vector (p, theta, v, omega, F)


def cartpole_jacobians(X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of :func:`cartpole_dynamics`, shapes (n, 4, 4) and (n, 4, 1)."""
    (_, ai, _), (_, bi, _) = _cartpole_accelerations(X, U, order=1)
    n = len(X)
    J = np.zeros((n, 4, 5))
    J[:, :, :4] = np.eye(4)
    J[:, 0, 2] += CP_DT
    J[:, 1, 3] += CP_DT
    J[:, 2, _CP_VARS] += CP_DT * ai
    J[:, 3, _CP_VARS] += CP_DT * bi
    return J[:, :, :4].copy(), J[:, :, 4:].copy()


def cartpole_hessian(X: np.ndarray, U: np.ndarray, L: np.ndarray) -> np.ndarray:
    """:math:`\\nabla^2_{(x,u)} (L_k^\\top F)`, shape (n, 5, 5) (only the accelerations are nonlinear)."""
    (_, _, aij), (_, _, bij) = _cartpole_accelerations(X, U)
    small = CP_DT * (L[:, 2, None, None] * aij + L[:, 3, None, None] * bij)
    H = np.zeros((len(X), 5, 5))
    idx = np.array(_CP_VARS)
    H[:, idx[:, None], idx[None, :]] = small
    return H


def cartpole(jacobians_only: bool = False, **overrides) -> OptimalControlProblem:
    """The cart-pole swing-up OCP; ``jacobians_only`` leaves out ``dynamics_hessian``."""
    N = overrides.pop("horizon", CP_N)
    x_max = np.full((N + 1, 4), np.inf)
    x_max[:, 0] = CP_PMAX
    data = dict(
        horizon=N, x0=np.zeros(4), dynamics=cartpole_dynamics, dynamics_jacobians=cartpole_jacobians,
        dynamics_hessian=None if jacobians_only else cartpole_hessian, Q=np.diag([1.0, 0.1, 0.1, 0.01]),
        R=np.array([[0.01]]), Q_terminal=np.diag([100.0, 1000.0, 100.0, 100.0]),
        x_ref=np.array([0.0, np.pi, 0.0, 0.0]), u_ref=np.zeros(1), u_min=[-CP_FMAX], u_max=[CP_FMAX],
        x_min=-x_max, x_max=x_max, name="cart-pole",
    )
    data.update(overrides)
    return OptimalControlProblem(**data)


# --------------------------------------------------------------------------- CasADi copies (IPOPT)


def casadi_dynamics(name: str):
    """CasADi function ``F(x, u)`` of the Euler step of ``"pendulum"``, ``"cart-pole"``, ``"acrobot"``,
    ``"unicycle"`` or ``"van der Pol"``."""
    import casadi as ca

    if name == "pendulum":
        x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
        f = ca.vertcat(x[1], -PD_GRAV * ca.sin(x[0]) - PD_DAMP * x[1] + u[0])
        return ca.Function("F", [x, u], [x + PD_DT * f])
    if name == "cart-pole":
        x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
        s, c, om, F = ca.sin(x[1]), ca.cos(x[1]), x[3], u[0]
        D = CP_MC + CP_MP * s**2
        a = (F + CP_MP * s * (CP_L * om**2 + CP_GRAV * c)) / D
        b = (-F * c - CP_MP * CP_L * om**2 * c * s - (CP_MC + CP_MP) * CP_GRAV * s) / (CP_L * D)
        return ca.Function("F", [x, u], [x + CP_DT * ca.vertcat(x[2], x[3], a, b)])
    if name == "acrobot":
        x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 1)
        a1, a2 = acrobot_rates(x[0], x[1], x[2], x[3], u[0], sin=ca.sin, cos=ca.cos)
        return ca.Function("F", [x, u], [x + AC_DT * ca.vertcat(x[2], x[3], a1, a2)])
    if name == "unicycle":
        x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
        return ca.Function("F", [x, u], [x + UC_DT * ca.vertcat(x[3] * ca.cos(x[2]), x[3] * ca.sin(x[2]), u[1], u[0])])
    if name == "van der Pol":
        x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
        return ca.Function("F", [x, u], [x + VDP_DT * ca.vertcat(*van_der_pol_rates(x[0], x[1], u[0]))])
    raise ValueError(f"unknown system {name!r}")
