r"""Settings of the quadrotor MPC: :class:`MPCWeights`, :class:`RecoveryMode`, :class:`MPCSettings` (frozen)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import solve_discrete_are

from ..engine.checks import check_positive_int, check_real, check_vector
from ..engine.solver import SQPOptions, make_qp_solver
from .disturbance import PushModel
from .model import NU, NX, PX, PY, THETA, QuadrotorParams, check_params, dynamics_jacobians, hover_thrust

__all__ = ["MPC_ACTIVE_SET_ITERATIONS", "SQP_TIME_BUDGET", "MPCSettings", "MPCWeights", "RecoveryMode"]

SQP_TIME_BUDGET = 0.008  # s per control step in mode="sqp" (benchmarks/bench_mpc.py measures what it gives)
#: KKT solves the active-set method gets before the interior-point method takes a step's QP (the engine's
#: default is 8): after a push the shifted working set is far from the new one, and the active set settles it
#: in fewer solves than the interior-point method plus its polish take.
MPC_ACTIVE_SET_ITERATIONS = 20
#: Decimal digits kept of the LQR terminal weight, relative to its largest entry: LAPACK's last bits depend on
#: the BLAS kernels the CPU selects (they differ by about 5e-15 of the largest entry) and a closed loop follows
#: them; quantized, every CPU flies the same controller.
TERMINAL_DIGITS = 10


def _quantized(values: np.ndarray, digits: int) -> np.ndarray:
    """``values`` on the grid :math:`10^{-d}\\,2^e`, :math:`2^e` the power of two just above :math:`\\max|v|`
    (exact, so the grid is the same for any last bits): the rounding noise below it goes."""
    largest = float(np.abs(values).max())
    if largest == 0.0:
        return values
    scale = math.ldexp(1.0, math.frexp(largest)[1])
    return np.round(values / scale, digits) * scale + 0.0  # + 0.0: no signed zeros


@dataclass(frozen=True)
class MPCWeights:
    """Diagonal weights of the MPC tracking cost (state order ``[px, vx, py, vy, theta, omega]``).

    Attributes
    ----------
    q, r : tuples of floats
        Diagonals of the stage weights :math:`Q` and :math:`R`.
    terminal : {"lqr"} or float
        :math:`Q_N`: ``"lqr"`` (default) is the cost-to-go :math:`P` of the discrete-time LQR
        of the hover, the solution of the Riccati equation
        :math:`P = Q + A^\top P A - A^\top P B (R + B^\top P B)^{-1} B^\top P A` at the
        linearization :math:`(A, B)` of the Euler model at hover; a number :math:`s` gives
        :math:`Q_N = s\\,Q`.
    """

    q: tuple[float, ...] = (200.0, 10.0, 200.0, 10.0, 20.0, 1.0)
    r: tuple[float, float] = (0.1, 0.1)
    terminal: str | float = "lqr"

    def __post_init__(self) -> None:
        check_vector(self.q, "MPCWeights.q", NX, minimum=0.0)
        r = check_vector(self.r, "MPCWeights.r", NU, minimum=0.0)
        if not np.all(r > 0):
            raise ValueError(f"MPCWeights.r must be positive (strictly convex QPs), got {self.r}")
        if self.terminal != "lqr":
            check_real(self.terminal, "MPCWeights.terminal (a scale, or 'lqr')", minimum=0.0)

    @property
    def Q(self) -> np.ndarray:
        return np.diag(np.asarray(self.q, dtype=float))

    @property
    def R(self) -> np.ndarray:
        return np.diag(np.asarray(self.r, dtype=float))

    def terminal_weight(self, params: QuadrotorParams | None = None) -> np.ndarray:
        """:math:`Q_N` for the model ``params`` (see ``terminal``)."""
        if self.terminal != "lqr":
            return float(self.terminal) * self.Q
        p = check_params(params)
        A, B = dynamics_jacobians(np.zeros(NX), np.full(NU, hover_thrust(p)), p)
        P = solve_discrete_are(A, B, self.Q, self.R)
        return _quantized(0.5 * (P + P.T), TERMINAL_DIGITS)


@dataclass(frozen=True)
class RecoveryMode:
    r"""When the :class:`MPCController` tracks attitude first (module docstring, "Recovery mode";
    ``MPCController(recovery_mode=...)``).

    Attributes
    ----------
    enter : float
        Position error (m) above which the recovery weights are used.
    leave : float
        Position error (m) below which the tracking weights are used again (at most ``enter``).
    attitude_scale : float
        Factor on the weights of :math:`\theta` and :math:`\omega` (stage and LQR terminal) while
        recovering.
    bounded_attitude_scale : float
        The same factor for an MPC with the robust altitude bound (``min_altitude``). Its back-off assumes
        that the prediction near the ground keeps the plan's attitude (:mod:`~quadrotor_lib.course.tightening`),
        so a flight thrown off the plan must turn upright before it flies back: with the default weights
        :math:`\theta` then weighs twice the position (:math:`20 \cdot 20` against :math:`200`), where
        ``attitude_scale`` leaves it below.
    """

    enter: float = 0.5
    leave: float = 0.25
    attitude_scale: float = 5.0
    bounded_attitude_scale: float = 20.0

    def __post_init__(self) -> None:
        check_real(self.enter, "RecoveryMode.enter", minimum=0.0, strict=True)
        check_real(self.leave, "RecoveryMode.leave", minimum=0.0)
        if self.leave > self.enter:
            raise ValueError(f"RecoveryMode.leave ({self.leave}) must be at most RecoveryMode.enter ({self.enter})")
        check_real(self.attitude_scale, "RecoveryMode.attitude_scale", minimum=0.0, strict=True)
        check_real(self.bounded_attitude_scale, "RecoveryMode.bounded_attitude_scale", minimum=0.0, strict=True)

    def next(self, z: np.ndarray, reference: np.ndarray, recovering: bool) -> bool:
        """Whether the step at state ``z`` (reference state ``reference``) recovers, given the last step's mode:
        the position error above ``enter``, or above ``leave`` while recovering (hysteresis)."""
        error = float(np.hypot(z[PX] - reference[PX], z[PY] - reference[PY]))
        return error > (self.leave if recovering else self.enter)

    def weights(self, tracking: MPCWeights, bounded: bool = False) -> MPCWeights:
        """The recovery weights: ``tracking`` with the attitude weights scaled (by ``bounded_attitude_scale`` for
        an MPC with the altitude bound, ``bounded``)."""
        scale = self.bounded_attitude_scale if bounded else self.attitude_scale
        q = tuple(w * (scale if k >= THETA else 1.0) for k, w in enumerate(tracking.q))
        return replace(tracking, q=q)


@dataclass(frozen=True)
class MPCSettings:
    """Settings of :class:`~quadrotor_lib.course.mpc.MPCController`, checked at construction.

    Attributes
    ----------
    horizon : int
        Prediction horizon :math:`N` (steps).
    mode : {"rti", "sqp"}
        One SQP iteration per step (real-time iteration), or SQP to convergence within
        ``SQP_TIME_BUDGET`` per step.
    min_altitude : float or None
        Lower bound :math:`y_{\\min}` on :math:`p_y`, soft and tightened against ``pushes``.
    pushes : PushModel or None
        The disturbance the altitude bound is made robust to (default: the course's bound, at most one push
        per second at instants the controller does not know, ``PushModel.course(known_instants=False)``;
        ``PushModel.course()`` uses the course's schedule); ``PushModel(bound=(0, 0, 0))`` gives the nominal bound.
    constraint_horizon : int or None
        The altitude bound holds on knots :math:`1..N_c` only (None: all :math:`N`).
    weights : MPCWeights
        Tracking weights.
    recovery_mode : RecoveryMode or None
        Attitude-first weights while the position error is large; None: the tracking weights always.
    slack_penalty : float
        L1 weight :math:`\\rho` of the soft altitude bound (it outbids the tracking cost of the
        rotation error at the loop exit).
    sqp_options : SQPOptions or None
        SQP settings, the QP method among them (default: Gauss-Newton Hessian, the default QP method with
        ``MPC_ACTIVE_SET_ITERATIONS`` active-set solves; in
        ``"sqp"`` mode at most 20 iterations within the time budget); ``"rti"`` forces one iteration, full
        steps, no budget, no final KKT measures.
    lift_angle : bool
        Lift the measured angle to the reference branch (``False`` is for comparison only).
    """

    horizon: int = 50
    mode: str = "rti"
    min_altitude: float | None = None
    pushes: PushModel | None = None
    constraint_horizon: int | None = None
    weights: MPCWeights = MPCWeights()
    recovery_mode: RecoveryMode | None = RecoveryMode()
    slack_penalty: float = 1e5
    sqp_options: SQPOptions | None = None
    lift_angle: bool = True

    def __post_init__(self) -> None:
        checked = {"horizon": check_positive_int(self.horizon, "horizon"),
                   "slack_penalty": check_real(self.slack_penalty, "slack_penalty", minimum=0.0, strict=True),
                   "lift_angle": bool(self.lift_angle)}
        if self.mode not in ("rti", "sqp"):
            raise ValueError(f"mode must be 'rti' or 'sqp', got {self.mode!r}")
        if self.min_altitude is not None:
            checked["min_altitude"] = check_real(self.min_altitude, "min_altitude")
        if self.constraint_horizon is not None:
            checked["constraint_horizon"] = check_positive_int(self.constraint_horizon, "constraint_horizon")
        for name, value in checked.items():
            object.__setattr__(self, name, value)
        for name, kind in (("pushes", PushModel), ("recovery_mode", RecoveryMode), ("sqp_options", SQPOptions)):
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise TypeError(f"{name} must be a {kind.__name__} or None, got {type(value).__name__}")
        if not isinstance(self.weights, MPCWeights):
            raise TypeError(f"weights must be an MPCWeights, got {type(self.weights).__name__}")

    def solver_options(self) -> SQPOptions:
        """The SQP settings of a step in this mode (class docstring)."""
        base = self.sqp_options or SQPOptions(
            hessian="gauss-newton", max_iterations=20, max_time=SQP_TIME_BUDGET,
            qp_solver=make_qp_solver("default", active_set_iterations=MPC_ACTIVE_SET_ITERATIONS))
        # RTI: one QP and no time budget, so a run does not depend on the machine's load
        rti = replace(base, max_iterations=1, line_search=False, max_time=None, final_kkt_measures=False)
        return rti if self.mode == "rti" else base
