r"""Builders for the course quadrotor: its optimal control problem and flat trajectories.

These know the quadrotor (:mod:`~quadrotor_lib.course.model`) but no manoeuvre: the looping
design (:mod:`~quadrotor_lib.course.looping`) and the MPC (:mod:`~quadrotor_lib.course.mpc`) both
build their problems here.
"""

from __future__ import annotations

import math

import numpy as np

from ..engine.ocp import OptimalControlProblem
from .model import NU, NX, PY, THETA, QuadrotorParams, check_params, dynamics_hessian, dynamics_jacobians, next_state

__all__ = ["quadrotor_ocp", "flat_trajectory", "altitude_bounds", "ALTITUDE", "THETA"]

ALTITUDE = PY  # index of p_y in the state


def altitude_bounds(horizon: int, min_altitude: float | np.ndarray) -> np.ndarray:
    """State lower bounds (N+1, 6): :math:`p_y \\ge` ``min_altitude`` (scalar or per knot; -inf: free), others free."""
    x_min = np.full((horizon + 1, NX), -np.inf)
    x_min[:, ALTITUDE] = min_altitude
    if np.any(np.isnan(x_min)) or np.any(x_min[:, ALTITUDE] == np.inf):
        raise ValueError(f"min_altitude must be finite or -inf, got {min_altitude!r}")
    return x_min


def flat_trajectory(
    positions: np.ndarray, params: QuadrotorParams | None = None, theta0: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    r"""States and thrusts that make the *Euler* model follow a position sequence exactly.

    The discrete quadrotor is differentially flat: from positions :math:`p_k` the Euler
    equations give :math:`v_k = (p_{k+1} - p_k)/\Delta t`, the specific force
    :math:`a_k + g e_y = (v_{k+1} - v_k)/\Delta t + g e_y` gives the body angle
    :math:`\theta_k = \operatorname{atan2}(-a_{x,k}, a_{y,k} + g)` and the total thrust
    :math:`m\|a_k + g e_y\|`, and two more differences give :math:`\omega_k` and the torque
    :math:`I(\omega_{k+1} - \omega_k)/\Delta t = r(u_1 - u_2)`. Positions are held constant
    past the end. Used as a dynamically consistent initial guess for the SQP; thrusts are
    clipped to the bounds, so the guess is exact only where they are not.

    Parameters
    ----------
    positions : ndarray, shape (N+1, 2)
        Sequence :math:`(p_x, p_y)`.
    params : QuadrotorParams, optional
    theta0 : float
        Branch of the unwrapped angle at the first knot (multiple of 2 pi is chosen near it).

    Returns
    -------
    states : ndarray, shape (N+1, 6)
    controls : ndarray, shape (N, 2)
    """
    p = check_params(params)
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2 or len(pos) < 2:
        raise ValueError(f"positions must have shape (N+1, 2) with N >= 1, got {pos.shape}")
    n = len(pos) - 1
    ext = np.concatenate([pos, np.repeat(pos[-1:], 4, axis=0)])
    vel = np.diff(ext, axis=0) / p.dt  # n+4
    acc = np.diff(vel, axis=0) / p.dt  # n+3
    theta = np.unwrap(_atan2(-acc[:, 0], acc[:, 1] + p.gravity))
    theta += 2 * np.pi * np.round((theta0 - theta[0]) / (2 * np.pi))
    thrust = p.mass * np.hypot(acc[:, 0], acc[:, 1] + p.gravity)
    omega = np.diff(theta) / p.dt  # n+2
    torque = p.inertia * np.diff(omega) / p.dt  # n+1
    states = np.column_stack([pos[:, 0], vel[: n + 1, 0], pos[:, 1], vel[: n + 1, 1], theta[: n + 1], omega[: n + 1]])
    diff = torque[:n] / p.arm
    controls = np.column_stack([0.5 * (thrust[:n] + diff), 0.5 * (thrust[:n] - diff)])
    return states, np.clip(controls, p.u_min, p.u_max)


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``atan2`` element by element through the C library (:func:`math.atan2`): ``numpy.arctan2`` runs
    another kernel on CPUs with AVX-512 (its last bits differ), which would make every plan CPU-dependent."""
    return np.fromiter(map(math.atan2, y.tolist(), x.tolist()), dtype=float, count=len(y))


def quadrotor_ocp(
    params: QuadrotorParams,
    horizon: int,
    x0: np.ndarray,
    *,
    Q: np.ndarray,
    R: np.ndarray,
    Q_terminal: np.ndarray,
    x_ref: np.ndarray,
    u_ref: np.ndarray,
    min_altitude: float | np.ndarray | None = None,
    state_bound_penalty: float | None = None,
    name: str = "quadrotor",
) -> OptimalControlProblem:
    """An :class:`OptimalControlProblem` with the course quadrotor dynamics and thrust bounds.

    ``min_altitude`` (a number, or one value per knot) adds :math:`p_y \\ge` ``min_altitude``
    on every state; it is hard unless ``state_bound_penalty`` is given.
    """
    x_min = None if min_altitude is None else altitude_bounds(horizon, min_altitude)
    return OptimalControlProblem(
        horizon=horizon,
        x0=x0,
        dynamics=lambda X, U: next_state(X, U, params),
        dynamics_jacobians=lambda X, U: dynamics_jacobians(X, U, params),
        dynamics_hessian=lambda X, U, L: dynamics_hessian(X, U, L, params),
        Q=Q,
        R=R,
        Q_terminal=Q_terminal,
        x_ref=x_ref,
        u_ref=u_ref,
        u_min=np.full(NU, params.u_min),
        u_max=np.full(NU, params.u_max),
        x_min=x_min,
        state_bound_penalty=state_bound_penalty,
        name=name,
    )
