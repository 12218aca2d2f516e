"""Planar quadrotor looping: a generic optimal-control engine, the course on top, and plots.

Two wings, each arrow an import direction (the engine imports nothing from the course):

- :mod:`.engine`, generic: ``checks`` / ``cost`` → ``ocp`` (problem) → ``solver`` (SQP and QP methods)
  → ``receding_horizon``; ``parallel`` (an ordered map on any executor); ``examples`` (other systems);
- :mod:`.course`, the quadrotor: ``model`` → ``quadrotor`` / ``looping`` (Part 1) → ``plan`` / ``mpc_settings`` /
  ``tightening`` / ``mpc`` (Part 2, the Bonus) → ``disturbance`` / ``simulator`` → ``metrics`` / ``robustness``
  (studies) / ``analysis``;
- :mod:`.viz` beside them: figures, animations, report macros.
"""

from .course.disturbance import PushModel
from .course.looping import LoopingDesign, looping_problem, looping_reference, solve_looping
from .course.metrics import CLOSURE_TOL, ROTATION_TOL, LoopMetrics, loop_metrics
from .course.model import QuadrotorParams, continuous_dynamics, dynamics_hessian, dynamics_jacobians, next_state
from .course.mpc import MPCController, MPCSettings, MPCStats, MPCWeights, RecoveryMode
from .course.plan import Plan
from .course.quadrotor import flat_trajectory, quadrotor_ocp
from .course.simulator import Flight, SimulationError, WrappedAngle, fly, push_steps, simulate, wrap_angle
from .course.tightening import RecoveryHeadroom, altitude_backoff, recovery_headroom
from .engine.ocp import OptimalControlProblem
from .engine.receding_horizon import RecedingHorizon
from .engine.solver import OCPQP, SQPIteration, SQPOptions, SQPResult, SQPStatus, solve_sqp

__all__ = [
    "QuadrotorParams",
    "continuous_dynamics",
    "next_state",
    "dynamics_jacobians",
    "dynamics_hessian",
    "OptimalControlProblem",
    "OCPQP",
    "SQPOptions",
    "SQPIteration",
    "SQPResult",
    "SQPStatus",
    "solve_sqp",
    "quadrotor_ocp",
    "flat_trajectory",
    "LoopingDesign",
    "looping_reference",
    "looping_problem",
    "solve_looping",
    "CLOSURE_TOL",
    "ROTATION_TOL",
    "LoopMetrics",
    "loop_metrics",
    "Plan",
    "MPCController",
    "MPCSettings",
    "RecedingHorizon",
    "MPCStats",
    "MPCWeights",
    "RecoveryMode",
    "altitude_backoff",
    "recovery_headroom",
    "RecoveryHeadroom",
    "PushModel",
    "simulate",
    "fly",
    "Flight",
    "push_steps",
    "wrap_angle",
    "WrappedAngle",
    "SimulationError",
]
