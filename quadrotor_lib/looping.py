r"""The looping manoeuvre: reference design, the Part-1 problem, and loop metrics.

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

from .model import (
    NU,
    NX,
    QuadrotorParams,
    check_params,
    dynamics_hessian,
    dynamics_jacobians,
    hover_thrust,
    next_state,
)
from .ocp import OptimalControlProblem, check_positive_int
from .solver import SQPOptions, SQPResult, solve_sqp

__all__ = [
    "LoopingDesign",
    "looping_reference",
    "looping_problem",
    "quadrotor_ocp",
    "flat_trajectory",
    "looping_initial_guess",
    "solve_looping",
    "LoopMetrics",
    "loop_metrics",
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
        for name in ("radius", "duration"):
            if not getattr(self, name) > 0:
                raise ValueError(f"LoopingDesign.{name} must be positive, got {getattr(self, name)!r}")
        if not self.t_start >= 0:
            raise ValueError(f"LoopingDesign.t_start must be >= 0, got {self.t_start!r}")
        for name in ("q_position", "q_velocity", "q_angle", "q_rate", "r_thrust", "q_terminal"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"LoopingDesign.{name} must be >= 0, got {getattr(self, name)!r}")
        if not self.r_thrust > 0:
            raise ValueError("LoopingDesign.r_thrust must be > 0 so that the QP subproblems are strictly convex")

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
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2 / d.duration  # zero outside the loop (tau clipped to 0 or 1)
    phi = 2 * np.pi * s
    dphi = 2 * np.pi * ds
    R = d.radius
    x_ref = np.stack(
        [R * np.sin(phi), R * np.cos(phi) * dphi, R * (1 - np.cos(phi)), R * np.sin(phi) * dphi, phi, dphi], axis=1
    )
    u_ref = np.full((horizon, NU), hover_thrust(p))
    return x_ref, u_ref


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
    theta = np.unwrap(np.arctan2(-acc[:, 0], acc[:, 1] + p.gravity))
    theta += 2 * np.pi * np.round((theta0 - theta[0]) / (2 * np.pi))
    thrust = p.mass * np.hypot(acc[:, 0], acc[:, 1] + p.gravity)
    omega = np.diff(theta) / p.dt  # n+2
    torque = p.inertia * np.diff(omega) / p.dt  # n+1
    states = np.column_stack([pos[:, 0], vel[: n + 1, 0], pos[:, 1], vel[: n + 1, 1], theta[: n + 1], omega[: n + 1]])
    diff = torque[:n] / p.arm
    controls = np.column_stack([0.5 * (thrust[:n] + diff), 0.5 * (thrust[:n] - diff)])
    return states, np.clip(controls, p.u_min, p.u_max)


def quadrotor_ocp(
    params: QuadrotorParams,
    horizon: int,
    x0: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    Q_terminal: np.ndarray,
    x_ref: np.ndarray,
    u_ref: np.ndarray,
    min_altitude: float | None = None,
    state_bound_penalty: float | None = None,
    name: str = "quadrotor",
) -> OptimalControlProblem:
    """An :class:`OptimalControlProblem` with the course quadrotor dynamics and thrust bounds.

    ``min_altitude`` adds :math:`p_y \\ge` ``min_altitude`` on every state; it is hard unless
    ``state_bound_penalty`` is given.
    """
    x_min = None
    if min_altitude is not None:
        if not np.isfinite(min_altitude):
            raise ValueError(f"min_altitude must be a finite number or None, got {min_altitude!r}")
        x_min = np.full((horizon + 1, NX), -np.inf)
        x_min[:, 2] = min_altitude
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
        p, horizon, np.zeros(NX), d.Q, d.R, d.Q_terminal, x_ref, u_ref, min_altitude=min_altitude,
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
    bounds; at N=250 about 30 of the 500 thrusts are clipped, around the start of the loop.

    With a ``min_altitude`` bound the reference altitude is lifted onto the bound first.
    """
    positions = problem.x_ref[:, [0, 2]].copy()
    lo, _ = problem.state_bounds()
    positions[:, 1] = np.maximum(positions[:, 1], lo[:, 2])
    return flat_trajectory(positions, params, theta0=float(problem.x0[4]))


@dataclass(frozen=True)
class LoopMetrics:
    """Figures of merit of a flown or planned looping.

    Attributes
    ----------
    rotation : float
        Final minus initial body angle in rad (:math:`2\\pi` for one loop).
    closure_error : float
        How closely the path comes back to its start once the body has turned through
        :math:`2\\pi` - ``rotation_tol``: the smallest distance to the initial position
        from that instant on, in m (inf if the body never turns that far).
    final_position_error : float
        Distance between the final and the initial position in m.
    closes : bool
        ``closure_error <= closure_tol``.
    min_altitude : float
        Smallest :math:`p_y` in m.
    max_tracking_error : float
        Largest position distance to the reference in m (NaN without reference).
    rms_tracking_error : float
        Root mean square of that distance in m (NaN without reference).
    completed : bool
        ``rotation >= 2 pi - rotation_tol`` and ``closes``.
    """

    rotation: float
    closure_error: float
    final_position_error: float
    closes: bool
    min_altitude: float
    max_tracking_error: float
    rms_tracking_error: float
    completed: bool


def loop_metrics(
    states: np.ndarray,
    reference: np.ndarray | None = None,
    closure_tol: float = 0.3,
    rotation_tol: float = 0.3,
) -> LoopMetrics:
    """Metrics of a trajectory ``states`` of shape (T+1, 6) (or (6, T+1), as the simulator returns).

    ``reference`` (same layout) gives the tracking errors, compared over the common length.
    """
    X = np.asarray(states, dtype=float)
    if X.ndim != 2 or NX not in X.shape or X.size == 0:
        raise ValueError(f"states must have shape (T+1, 6) or (6, T+1), got {X.shape}")
    if X.shape[1] != NX:
        X = X.T
    if not np.all(np.isfinite(X)):
        raise ValueError("states must be finite (no NaN or inf)")
    turned = X[:, 4] - X[0, 4]
    rotation = float(turned[-1])
    dist = np.hypot(X[:, 0] - X[0, 0], X[:, 2] - X[0, 2])
    after = np.flatnonzero(turned >= 2 * np.pi - rotation_tol)
    closure = float(dist[after[0] :].min()) if after.size else float("inf")
    max_err = rms_err = float("nan")
    if reference is not None:
        ref = np.asarray(reference, dtype=float)
        if ref.ndim == 2 and ref.shape[1] != NX and ref.shape[0] == NX:
            ref = ref.T
        if ref.ndim != 2 or ref.shape[1] != NX or len(ref) == 0:
            raise ValueError(f"reference must have shape (T+1, 6) or (6, T+1), got {ref.shape}")
        n = min(len(ref), len(X))
        err = np.hypot(X[:n, 0] - ref[:n, 0], X[:n, 2] - ref[:n, 2])
        max_err, rms_err = float(err.max()), float(np.sqrt(np.mean(err**2)))
    closes = closure <= closure_tol
    return LoopMetrics(
        rotation=rotation,
        closure_error=closure,
        final_position_error=float(dist[-1]),
        closes=closes,
        min_altitude=float(X[:, 2].min()),
        max_tracking_error=max_err,
        rms_tracking_error=rms_err,
        completed=bool(closes and rotation >= 2 * np.pi - rotation_tol),
    )
