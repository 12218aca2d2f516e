r"""The course simulator: Euler steps of the quadrotor under a feedback controller, with pushes.

Matches the course's ``simulate(z0, controller, horizon_length, disturbance=False)``:
``controller(z, i)`` is called with the state and the time index and returns the two
thrusts, which are applied *as given* (no clipping, so a controller that leaves
:math:`[u_{\min}, u_{\max}]` shows up in the record). With ``disturbance=True``, every
second (every ``1/dt`` = 25 steps, starting at step 0) independent uniform draws in
:math:`[-1, 1]` are added to :math:`v_x`, :math:`v_y` and :math:`\omega` of the state just
computed, :math:`z_{i+1}`. The keyword-only ``seed`` (or ``rng``) makes a run reproducible.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .model import NU, NX, QuadrotorParams, check_params, next_state
from .ocp import check_positive_int

__all__ = ["simulate", "push_steps", "SimulationError", "PUSHED_STATES"]

PUSHED_STATES = (1, 3, 5)  # vx, vy, omega


class SimulationError(ValueError):
    """A controller returned something the simulator cannot apply."""


def push_steps(horizon_length: int, params: QuadrotorParams | None = None) -> np.ndarray:
    """Indices ``i`` at which a push is added to :math:`z_{i+1}` (every second from step 0)."""
    p = check_params(params)
    return np.arange(0, horizon_length, p.steps_per_second)


def simulate(
    z0: np.ndarray,
    controller: Callable[[np.ndarray, int], np.ndarray],
    horizon_length: int,
    disturbance: bool = False,
    *,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
    params: QuadrotorParams | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Simulate ``horizon_length`` steps from ``z0`` under ``controller``.

    Parameters
    ----------
    z0 : ndarray, shape (6,)
        Initial state :math:`[p_x, v_x, p_y, v_y, \\theta, \\omega]`.
    controller : callable
        ``controller(z, i) -> u`` with ``u`` of shape (2,).
    horizon_length : int
        Number of steps :math:`T`.
    disturbance : bool
        Add a random push every second.
    seed : int, optional
        Seed of the push generator (ignored when ``rng`` is given).
    rng : numpy.random.Generator, optional
        Generator of the pushes.
    params : QuadrotorParams, optional
        Model parameters (course values by default).

    Returns
    -------
    t : ndarray, shape (T+1,)
    z : ndarray, shape (6, T+1)
    u : ndarray, shape (2, T)

    Raises
    ------
    SimulationError
        When the controller returns a wrong shape or a non-finite value (the message names the step).
    """
    p = check_params(params)
    z0 = np.asarray(z0, dtype=float)
    if z0.shape != (NX,):
        raise ValueError(f"z0 must have shape ({NX},), got {z0.shape}")
    if not np.all(np.isfinite(z0)):
        raise ValueError("z0 must be finite (no NaN or inf)")
    T = check_positive_int(horizon_length, "horizon_length")
    if not callable(controller):
        raise TypeError("controller must be callable as controller(z, i)")
    if disturbance and rng is None:
        rng = np.random.default_rng(seed)
    t = np.arange(T + 1) * p.dt
    z = np.empty((NX, T + 1))
    u = np.zeros((NU, T))
    z[:, 0] = z0
    every = p.steps_per_second
    for i in range(T):
        ui = np.asarray(controller(z[:, i].copy(), i), dtype=float)
        if ui.shape != (NU,):
            raise SimulationError(f"controller returned shape {ui.shape} at step {i}; expected ({NU},)")
        if not np.all(np.isfinite(ui)):
            raise SimulationError(f"controller returned a non-finite control {ui} at step {i}")
        u[:, i] = ui
        z[:, i + 1] = next_state(z[:, i], ui, p)
        if disturbance and i % every == 0:
            z[PUSHED_STATES, i + 1] += rng.uniform(-1.0, 1.0, size=len(PUSHED_STATES))
    return t, z, u
