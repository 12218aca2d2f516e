"""Planar quadrotor looping: model, generic OCP, sparse SQP, MPC, simulator and plots.

Layout (each arrow an import direction): ``model`` → ``ocp`` (problem) → ``solver``
→ ``quadrotor`` / ``looping`` (problem builders, the Part-1 design) → ``receding_horizon`` / ``mpc`` (controller)
→ ``simulator`` / ``disturbance`` → ``robustness`` (studies) → ``viz`` (figures, animations, report macros).
"""

from .disturbance import PushModel
from .looping import LoopingDesign, looping_problem, looping_reference, solve_looping
from .metrics import CLOSURE_TOL, ROTATION_TOL, LoopMetrics, loop_metrics
from .model import QuadrotorParams, continuous_dynamics, dynamics_hessian, dynamics_jacobians, next_state
from .mpc import MPCController, MPCSettings, MPCStats, MPCWeights, RecoveryMode
from .ocp import OptimalControlProblem
from .quadrotor import flat_trajectory, quadrotor_ocp
from .receding_horizon import RecedingHorizon
from .simulator import Flight, SimulationError, WrappedAngle, fly, push_steps, simulate, wrap_angle
from .solver import OCPQP, SQPIteration, SQPOptions, SQPResult, SQPStatus, solve_sqp
from .tightening import RecoveryHeadroom, altitude_backoff, recovery_headroom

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
