r"""The course simulator: Euler steps of the quadrotor under a feedback controller, with pushes.

:func:`simulate` matches the course's ``simulate(z0, controller, horizon_length,
disturbance=False)``: ``controller(z, i)`` is called with the state and the time index and
returns the two thrusts, which are applied *as given* (no clipping, so a controller that
leaves :math:`[u_{\min}, u_{\max}]` shows up in the record). With ``disturbance=True``,
every second (every ``1/dt`` = 25 steps, starting at step 0) independent uniform draws in
:math:`[-1, 1]` are added to :math:`v_x`, :math:`v_y` and :math:`\omega` of the state just
computed, :math:`z_{i+1}` (the :class:`~quadrotor_lib.course.disturbance.PushModel` of the
course). The keyword-only ``seed`` (or ``rng``) makes a run reproducible and
``push_scale`` scales the pushes (uniform in :math:`[-s, s]`).

It returns the course's layout, ``z`` of shape (6, T+1). The rest of the library is
time-major: :func:`fly` runs the same loop and returns a :class:`Flight` with states of
shape (T+1, 6) and the pushes it drew; :meth:`Flight.from_course` converts a course
record. That is the one place where the layout changes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..engine.checks import check_positive_int, check_real
from .disturbance import PUSHED_STATES, PushModel
from .model import NU, NX, QuadrotorParams, check_params, next_state

__all__ = ["simulate", "fly", "Flight", "push_steps", "SimulationError", "WrappedAngle", "wrap_angle"]

Controller = Callable[[np.ndarray, int], np.ndarray]


class SimulationError(ValueError):
    """A controller returned something the simulator cannot apply."""


def wrap_angle(z: np.ndarray) -> np.ndarray:
    """Copy of the state with :math:`\\theta` wrapped to :math:`[-\\pi, \\pi)`, as an attitude estimate reports it."""
    out = np.array(z, dtype=float)
    out[..., 4] = (out[..., 4] + np.pi) % (2 * np.pi) - np.pi
    return out


@dataclass(frozen=True)
class WrappedAngle:
    """A controller that sees the state with its angle wrapped (:func:`wrap_angle`) before ``controller``."""

    controller: Controller

    def __call__(self, z: np.ndarray, i: int) -> np.ndarray:
        return self.controller(wrap_angle(z), i)


@dataclass(frozen=True)
class Flight:
    """A time-major record of one simulated flight.

    Attributes
    ----------
    t : ndarray, shape (T+1,)
        Times in s.
    states : ndarray, shape (T+1, 6)
    controls : ndarray, shape (T, 2)
    pushes : ndarray, shape (T, 3)
        Push :math:`(\\Delta v_x, \\Delta v_y, \\Delta\\omega)` added to ``states[i+1]`` (zero rows without one).
    """

    t: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    pushes: np.ndarray

    @classmethod
    def from_course(cls, t: np.ndarray, z: np.ndarray, u: np.ndarray, pushes: np.ndarray | None = None) -> Flight:
        """Convert the course layout ``z`` (6, T+1), ``u`` (2, T) to a time-major record."""
        t, z, u = (np.asarray(a, dtype=float) for a in (t, z, u))
        T = t.size - 1
        if z.shape != (NX, T + 1) or u.shape != (NU, T):
            raise ValueError(f"expected t (T+1,), z ({NX}, T+1), u ({NU}, T), got {t.shape}, {z.shape}, {u.shape}")
        pushes = np.zeros((T, len(PUSHED_STATES))) if pushes is None else np.asarray(pushes, dtype=float)
        return cls(t, z.T.copy(), u.T.copy(), pushes)

    def to_course(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The course layout ``(t, z (6, T+1), u (2, T))``."""
        return self.t, self.states.T.copy(), self.controls.T.copy()

    @property
    def push_steps(self) -> np.ndarray:
        """Steps ``i`` whose push (added to ``states[i+1]``) is nonzero."""
        return np.flatnonzero(np.any(self.pushes != 0.0, axis=1))


def push_steps(horizon_length: int, params: QuadrotorParams | None = None) -> np.ndarray:
    """Indices ``i`` at which the course adds a push to :math:`z_{i+1}` (every second from step 0)."""
    return PushModel.course(params).push_steps(horizon_length)


def fly(
    z0: np.ndarray,
    controller: Controller,
    steps: int,
    *,
    pushes: PushModel | None = None,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
    params: QuadrotorParams | None = None,
) -> Flight:
    """Simulate ``steps`` Euler steps from ``z0`` under ``controller``, with ``pushes`` (None: none).

    Same loop as :func:`simulate` (which calls it), time-major result. Pushes are drawn
    from ``rng`` (or ``numpy.random.default_rng(seed)``) at the push steps only, in order,
    so a seed fixes them whatever the controller does.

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
    T = check_positive_int(steps, "horizon_length")
    if not callable(controller):
        raise TypeError("controller must be callable as controller(z, i)")
    if pushes is not None and not isinstance(pushes, PushModel):
        raise TypeError(f"pushes must be a PushModel or None, got {type(pushes).__name__}")
    if pushes is not None and rng is None:
        rng = np.random.default_rng(seed)
    t = np.arange(T + 1) * p.dt
    z = np.empty((T + 1, NX))
    u = np.zeros((T, NU))
    w = np.zeros((T, len(PUSHED_STATES)))
    z[0] = z0
    push_at = pushes.is_push_step(np.arange(T)) if pushes is not None else np.zeros(T, dtype=bool)
    for i in range(T):
        ui = np.asarray(controller(z[i].copy(), i), dtype=float)
        if ui.shape != (NU,):
            raise SimulationError(f"controller returned shape {ui.shape} at step {i}; expected ({NU},)")
        if not np.all(np.isfinite(ui)):
            raise SimulationError(f"controller returned a non-finite control {ui} at step {i}")
        u[i] = ui
        z[i + 1] = next_state(z[i], ui, p)
        if push_at[i]:
            w[i] = pushes.sample(rng)
            z[i + 1, PUSHED_STATES] += w[i]
    return Flight(t, z, u, w)


def simulate(
    z0: np.ndarray,
    controller: Controller,
    horizon_length: int,
    disturbance: bool = False,
    *,
    push_scale: float = 1.0,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
    params: QuadrotorParams | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Simulate ``horizon_length`` steps from ``z0`` under ``controller`` (the course's signature).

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
    push_scale : float
        Pushes uniform in :math:`[-s, s]` (1.0: the course).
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
    """
    p = check_params(params)
    scale = check_real(push_scale, "push_scale", minimum=0.0)
    pushes = PushModel.course(p, scale) if disturbance else None
    return fly(z0, controller, horizon_length, pushes=pushes, seed=seed, rng=rng, params=p).to_course()
