r"""The planar quadrotor of the course: parameters, dynamics and their derivatives.

State :math:`x = [p_x, v_x, p_y, v_y, \theta, \omega]`, control :math:`u = [u_1, u_2]`
(rotor thrusts in N). The continuous dynamics are

.. math::

    \dot p_x = v_x,\quad m \dot v_x = -(u_1 + u_2)\sin\theta,\quad
    \dot p_y = v_y,\quad m \dot v_y = (u_1 + u_2)\cos\theta - m g,\quad
    \dot\theta = \omega,\quad I \dot\omega = r (u_1 - u_2),

and the discrete model is their explicit Euler step
:math:`x_{k+1} = F(x_k, u_k) = x_k + \Delta t\, f(x_k, u_k)`.

Every function is vectorized: ``x`` may have shape ``(6,)`` or ``(N, 6)`` and ``u``
shape ``(2,)`` or ``(N, 2)``; the time axis comes first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.checks import check_real

__all__ = [
    "NX",
    "NU",
    "PX",
    "VX",
    "PY",
    "VY",
    "THETA",
    "OMEGA",
    "STATE_NAMES",
    "STATE_UNITS",
    "CONTROL_NAMES",
    "QuadrotorParams",
    "check_params",
    "continuous_dynamics",
    "next_state",
    "dynamics_jacobians",
    "dynamics_hessian",
    "hover_thrust",
]

NX = 6
NU = 2
#: Named indices of the state :math:`[p_x, v_x, p_y, v_y, \theta, \omega]`.
PX, VX, PY, VY, THETA, OMEGA = range(NX)
STATE_NAMES = ("p_x", "v_x", "p_y", "v_y", "theta", "omega")
STATE_UNITS = ("m", "m/s", "m", "m/s", "rad", "rad/s")
CONTROL_NAMES = ("u_1", "u_2")


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical and numerical parameters of the course quadrotor.

    Attributes
    ----------
    mass : float
        Mass :math:`m` in kg.
    inertia : float
        Moment of inertia :math:`I` in kg m^2.
    arm : float
        Distance :math:`r` from the centre to each rotor in m.
    gravity : float
        Gravity :math:`g` in m/s^2.
    dt : float
        Euler time step :math:`\\Delta t` in s.
    u_min, u_max : float
        Bounds on each rotor thrust in N.
    """

    mass: float = 0.5
    inertia: float = 0.1
    arm: float = 0.15
    gravity: float = 9.81
    dt: float = 0.04
    u_min: float = 0.0
    u_max: float = 10.0

    def __post_init__(self) -> None:
        for name in ("mass", "inertia", "arm", "gravity", "dt"):
            check_real(getattr(self, name), f"QuadrotorParams.{name}", minimum=0.0, strict=True)
        lo = check_real(self.u_min, "QuadrotorParams.u_min")
        hi = check_real(self.u_max, "QuadrotorParams.u_max")
        if lo > hi:
            raise ValueError(f"QuadrotorParams needs u_min <= u_max, got u_min={lo!r}, u_max={hi!r}")

    @property
    def steps_per_second(self) -> int:
        """Number of Euler steps in one second (25 for the course ``dt``; at least 1)."""
        return max(1, int(round(1.0 / self.dt)))


def check_params(params: QuadrotorParams | None) -> QuadrotorParams:
    """Return ``params``, or the course defaults for ``None``; TypeError for anything else."""
    if params is None:
        return QuadrotorParams()
    if not isinstance(params, QuadrotorParams):
        raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
    return params


def hover_thrust(params: QuadrotorParams | None = None) -> float:
    """Thrust of each rotor that holds the quadrotor still, :math:`m g / 2`."""
    params = check_params(params)
    return 0.5 * params.mass * params.gravity


def _split(x: np.ndarray, u: np.ndarray):
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    if x.shape[-1] != NX:
        raise ValueError(f"x must have last dimension {NX}, got shape {x.shape}")
    if u.shape[-1] != NU:
        raise ValueError(f"u must have last dimension {NU}, got shape {u.shape}")
    return x, u


def continuous_dynamics(x: np.ndarray, u: np.ndarray, params: QuadrotorParams | None = None) -> np.ndarray:
    r"""Time derivative :math:`f(x, u)` of the state, same shape as ``x``."""
    p = check_params(params)
    x, u = _split(x, u)
    theta = x[..., 4]
    thrust = u[..., 0] + u[..., 1]
    components = np.broadcast_arrays(
        x[..., 1],
        -thrust * np.sin(theta) / p.mass,
        x[..., 3],
        thrust * np.cos(theta) / p.mass - p.gravity,
        x[..., 5],
        p.arm * (u[..., 0] - u[..., 1]) / p.inertia,
    )
    return np.stack(components, axis=-1)


def next_state(x: np.ndarray, u: np.ndarray, params: QuadrotorParams | None = None) -> np.ndarray:
    r"""Explicit Euler step :math:`F(x, u) = x + \Delta t f(x, u)`."""
    p = check_params(params)
    x, u = _split(x, u)
    return x + p.dt * continuous_dynamics(x, u, p)


def dynamics_jacobians(
    x: np.ndarray, u: np.ndarray, params: QuadrotorParams | None = None
) -> tuple[np.ndarray, np.ndarray]:
    r"""Jacobians :math:`A = \partial F / \partial x` and :math:`B = \partial F / \partial u`.

    Returns arrays of shape ``(..., 6, 6)`` and ``(..., 6, 2)``.
    """
    p = check_params(params)
    x, u = _split(x, u)
    batch = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
    s, c = np.sin(x[..., 4]), np.cos(x[..., 4])
    thrust = u[..., 0] + u[..., 1]
    dt = p.dt
    A = np.zeros(batch + (NX, NX))
    A[..., range(NX), range(NX)] = 1.0
    A[..., 0, 1] = dt
    A[..., 2, 3] = dt
    A[..., 4, 5] = dt
    A[..., 1, 4] = -dt * thrust * c / p.mass
    A[..., 3, 4] = -dt * thrust * s / p.mass
    B = np.zeros(batch + (NX, NU))
    B[..., 1, :] = (-dt * s / p.mass)[..., None]
    B[..., 3, :] = (dt * c / p.mass)[..., None]
    B[..., 5, 0] = dt * p.arm / p.inertia
    B[..., 5, 1] = -dt * p.arm / p.inertia
    return A, B


def dynamics_hessian(
    x: np.ndarray, u: np.ndarray, lam: np.ndarray, params: QuadrotorParams | None = None
) -> np.ndarray:
    r"""Weighted second derivative :math:`\sum_i \lambda_i \nabla^2_{(x,u)} F_i(x, u)`.

    Only :math:`v_x` and :math:`v_y` depend nonlinearly on :math:`(\theta, u_1, u_2)`, so
    the result is zero outside those rows and columns. Returns shape ``(..., 8, 8)``
    ordered as ``[x, u]``.
    """
    p = check_params(params)
    x, u = _split(x, u)
    lam = np.asarray(lam, dtype=float)
    batch = np.broadcast_shapes(x.shape[:-1], u.shape[:-1], lam.shape[:-1])
    s, c = np.sin(x[..., 4]), np.cos(x[..., 4])
    thrust = u[..., 0] + u[..., 1]
    k = p.dt / p.mass
    lx, ly = lam[..., 1], lam[..., 3]
    H = np.zeros(batch + (NX + NU, NX + NU))
    # F_1 = vx - k T sin(theta);  F_3 = vy + k (T cos(theta) - m g)
    H[..., 4, 4] = k * thrust * (lx * s - ly * c)
    cross = -k * (lx * c + ly * s)
    for j in (NX, NX + 1):
        H[..., 4, j] = cross
        H[..., j, 4] = cross
    return H
