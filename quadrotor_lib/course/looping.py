r"""The looping manoeuvre: reference design and the Part-1 (and Bonus) problem.

Cost design
-----------
The quadrotor starts hovering at the origin, flies one vertical circle of radius
:math:`R` centred at :math:`(0, R)` and ends hovering at the origin. The circle is
parametrized by the angle :math:`\varphi(t)` travelled along it,

.. math::

    p_x = R \sin\varphi,\qquad p_y = R(1 - \cos\varphi),

and :math:`\varphi` rises from 0 to :math:`2\pi` between :math:`t_0` and
:math:`t_0 + T` along the quintic smooth step :math:`s(\tau) = 10\tau^3 - 15\tau^4 + 6\tau^5`
(zero velocity and acceleration at both ends, so the manoeuvre starts and ends in hover).
The reference body angle is :math:`\bar\theta = \varphi`: the thrust direction
:math:`(-\sin\theta, \cos\theta)` then points to the centre of the circle, *into* the
loop, so following the reference means turning the body through a full :math:`2\pi`.
Reference velocities and rate are the time derivatives of this path, the reference
thrust is hover, :math:`\bar u = m g / 2`.

This reference is a geometric wish, not a feasible trajectory (gravity and the
tangential acceleration tilt the thrust away from the centre), so the optimizer has a
real trade-off to resolve: position and angle are weighted strongly, velocities and rate
lightly, thrust deviations lightly, and the terminal state (hover at the origin) strongly
so the loop closes. A loop duration :math:`T` of a few seconds makes the speed at the top
exceed :math:`\sqrt{gR}`, so the quadrotor can fly upside down with positive thrust.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.checks import check_positive_int, check_real
from ..engine.ocp import OptimalControlProblem
from ..engine.solver import SQPOptions, SQPResult, solve_sqp
from .model import NU, NX, QuadrotorParams, check_params, hover_thrust
from .quadrotor import flat_trajectory, quadrotor_ocp

__all__ = [
    "LoopingDesign",
    "looping_reference",
    "looping_problem",
    "looping_initial_guess",
    "solve_looping",
]


@dataclass(frozen=True)
class LoopingDesign:
    """Geometry, timing and weights of the looping cost.

    Attributes
    ----------
    radius : float
        Circle radius :math:`R` in m.
    t_start : float
        Hover time before the loop, :math:`t_0`, in s.
    duration : float
        Loop duration :math:`T` in s.
    q_position, q_velocity, q_angle, q_rate : float
        Diagonal of :math:`Q` for positions, velocities, angle and rate.
    r_thrust : float
        Diagonal of :math:`R`.
    q_terminal : float
        Diagonal of :math:`Q_N` (all states).
    """

    radius: float = 1.0
    t_start: float = 1.0
    duration: float = 2.5
    q_position: float = 100.0
    q_velocity: float = 1.0
    q_angle: float = 10.0
    q_rate: float = 0.1
    r_thrust: float = 0.1
    q_terminal: float = 1000.0

    def __post_init__(self) -> None:
        for name in ("radius", "duration", "r_thrust"):  # r_thrust > 0: strictly convex QP subproblems
            check_real(getattr(self, name), f"LoopingDesign.{name}", minimum=0.0, strict=True)
        for name in ("t_start", "q_position", "q_velocity", "q_angle", "q_rate", "q_terminal"):
            check_real(getattr(self, name), f"LoopingDesign.{name}", minimum=0.0)

    @property
    def Q(self) -> np.ndarray:
        """Stage state weight :math:`Q`."""
        return np.diag([self.q_position, self.q_velocity, self.q_position, self.q_velocity, self.q_angle, self.q_rate])

    @property
    def R(self) -> np.ndarray:
        """Stage control weight :math:`R`."""
        return self.r_thrust * np.eye(NU)

    @property
    def Q_terminal(self) -> np.ndarray:
        """Terminal weight :math:`Q_N`."""
        return self.q_terminal * np.eye(NX)


def looping_reference(
    params: QuadrotorParams | None = None, horizon: int = 250, design: LoopingDesign | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Reference states (N+1, 6) and controls (N, 2) of the looping, sampled every ``dt``."""
    p = check_params(params)
    d = design or LoopingDesign()
    t = np.arange(horizon + 1) * p.dt
    tau = np.clip((t - d.t_start) / d.duration, 0.0, 1.0)
    tau2 = tau * tau  # products, not tau**3: numpy's power runs another kernel on CPUs with AVX-512
    s = tau2 * tau * (10 - 15 * tau + 6 * tau2)
    ds = 30 * tau**2 * (1 - tau) ** 2 / d.duration  # zero outside the loop (tau clipped to 0 or 1)
    phi = 2 * np.pi * s
    dphi = 2 * np.pi * ds
    R = d.radius
    x_ref = np.stack(
        [R * np.sin(phi), R * np.cos(phi) * dphi, R * (1 - np.cos(phi)), R * np.sin(phi) * dphi, phi, dphi], axis=1
    )
    u_ref = np.full((horizon, NU), hover_thrust(p))
    return x_ref, u_ref


def looping_problem(
    params: QuadrotorParams | None = None,
    horizon: int = 250,
    min_altitude: float | None = None,
    design: LoopingDesign | None = None,
) -> OptimalControlProblem:
    """The Part-1 (and Bonus, with ``min_altitude=0.0``) looping problem from the origin.

    State bounds are hard here: ``min_altitude`` adds :math:`p_y \\ge` ``min_altitude``
    at every knot.
    """
    p = check_params(params)
    d = design or LoopingDesign()
    horizon = check_positive_int(horizon, "horizon")
    if min_altitude is not None:
        if isinstance(min_altitude, bool) or not isinstance(min_altitude, int | float | np.number):
            raise TypeError(f"min_altitude must be a number or None, got {type(min_altitude).__name__}")
        if not min_altitude <= 0.0:
            raise ValueError(
                f"min_altitude must be <= 0 (the looping starts at the origin, p_y = 0), got {min_altitude!r}"
            )
    x_ref, u_ref = looping_reference(p, horizon, d)
    return quadrotor_ocp(
        p, horizon, np.zeros(NX), Q=d.Q, R=d.R, Q_terminal=d.Q_terminal, x_ref=x_ref, u_ref=u_ref,
        min_altitude=min_altitude,
        name="looping" if min_altitude is None else f"looping (p_y >= {min_altitude:g})",
    )


def solve_looping(
    params: QuadrotorParams | None = None,
    horizon: int = 250,
    min_altitude: float | None = None,
    design: LoopingDesign | None = None,
    options: SQPOptions | None = None,
) -> SQPResult:
    """Build :func:`looping_problem` and solve it with :func:`solve_sqp`.

    The initial guess is :func:`looping_initial_guess` (the flat trajectory of the
    reference path), which already loops; it is dynamically consistent except where its
    thrusts had to be clipped to the bounds.
    """
    problem = looping_problem(params, horizon, min_altitude, design)
    x_guess, u_guess = looping_initial_guess(problem, params)
    return solve_sqp(problem, x_guess, u_guess, options=options)


def looping_initial_guess(
    problem: OptimalControlProblem, params: QuadrotorParams | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Initial guess: :func:`flat_trajectory` of the reference path.

    It is dynamically consistent (exact Euler flight) wherever the flat thrusts lie in the
    bounds; elsewhere (around the start of the loop) they are clipped to the bounds.

    With a ``min_altitude`` bound the reference altitude is lifted onto the bound first.
    """
    positions = problem.x_ref[:, [0, 2]].copy()
    lo, _ = problem.state_bounds()
    positions[:, 1] = np.maximum(positions[:, 1], lo[:, 2])
    return flat_trajectory(positions, params, theta0=float(problem.x0[4]))
