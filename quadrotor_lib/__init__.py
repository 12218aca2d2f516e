"""Planar quadrotor looping: model, generic OCP, sparse SQP, MPC, simulator and plots."""

from .looping import LoopingDesign, LoopMetrics, loop_metrics, looping_problem, looping_reference, solve_looping
from .model import QuadrotorParams, continuous_dynamics, dynamics_hessian, dynamics_jacobians, next_state
from .mpc import MPCController, MPCStats, MPCWeights
from .ocp import OptimalControlProblem
from .simulator import SimulationError, push_steps, simulate
from .solver import OCPQP, SQPIteration, SQPOptions, SQPResult, SQPStatus, solve_sqp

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
    "LoopingDesign",
    "LoopMetrics",
    "looping_reference",
    "looping_problem",
    "solve_looping",
    "loop_metrics",
    "MPCController",
    "MPCStats",
    "MPCWeights",
    "simulate",
    "push_steps",
    "SimulationError",
]
