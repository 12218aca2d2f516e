r"""A sparse, globalized SQP solver for :class:`~quadrotor_lib.engine.ocp.OptimalControlProblem`.

:func:`solve_sqp` linearizes the problem once per iterate, solves one structured QP through a
:class:`~quadrotor_lib.engine.solver.interface.QPSolver` (by default the active-set method on the KKT system,
factored by a Riccati recursion; when the active set does not settle, an interior-point method on the
same recursion, then Clarabel through qpsolvers; any qpsolvers backend by name) with the Hessian
safeguards of a Lagrangian Hessian, and takes a filter line-search step.
Modules, one job each, in the order of the iteration:

======================  =================================================================
``options``             :class:`SQPOptions`, checked at construction
``inputs``              checks of the guesses and of the shapes the user's callbacks return
``linearization``       :class:`Point` and :class:`Linearization`: the iterate evaluated once
``kkt``                 KKT measures and the scaled (IPOPT-style) convergence test
``hessian``             exact, finite-difference and Gauss-Newton Hessian blocks
``convexify``           Riccati convexification and the inertia tests (Riccati pivots)
``subproblem``          one QP per candidate Hessian: inertia correction, fixed set, damping, Gauss-Newton
``qp``                  :class:`OCPQP`: variable and bound-row layout, QP assembly, working sets
``interface``           :class:`QPData`, :class:`QPSolution`, :class:`QPSolver`: the QP-solver interface
``riccati``             the Riccati recursion on the KKT system (numba kernels: factor, solve, product)
``kkt_system``          the KKT algebra: stage blocks, Riccati factorization, KKT order, fixed-variable penalty
``active_set``          :class:`ActiveSetSolver`: the primal-dual active-set method
``active_set_steps``    its steps (solve the set, propose, advance), compiled with numba
``interior_point``      :class:`InteriorPointSolver`: Mehrotra's interior-point method on the Riccati recursion
``qpsolvers_backend``   :class:`QpsolversSolver`: any qpsolvers backend, bound screening, option checks
``cascade``             :class:`QPCascade` (a first method, then a fallback it polishes), the options' choice
``faults``              fault injection: a wrapping solver failing a seeded fraction of the QPs
``globalization``       the filter and L1-merit line search
``driver``              :func:`solve_sqp`: the loop and its termination
``elastic``             the elastic phase after an infeasible QP: state bounds penalized, then the hard problem
``results``             :class:`SQPIteration`, :class:`SQPResult`
``status``              :class:`SQPStatus`, :class:`QPStatus` (``str`` enums)
``errors``              :class:`SQPError`, :class:`InvalidOptionError`, :class:`InvalidInputError`
======================  =================================================================
"""

from .driver import solve_sqp
from .errors import InvalidInputError, InvalidOptionError, SQPError
from .interface import QPData, QPSolution, QPSolver
from .options import SQPOptions
from .qp import OCPQP
from .qpsolvers_backend import BACKEND_DEFAULT_OPTIONS
from .registry import QP_METHODS, make_qp_solver
from .results import SQPIteration, SQPResult
from .status import QPStatus, SQPStatus

__all__ = [
    "solve_sqp",
    "SQPOptions",
    "SQPStatus",
    "SQPIteration",
    "SQPResult",
    "OCPQP",
    "QPData",
    "QPSolution",
    "QPSolver",
    "make_qp_solver",
    "QP_METHODS",
    "QPStatus",
    "SQPError",
    "InvalidOptionError",
    "InvalidInputError",
    "BACKEND_DEFAULT_OPTIONS",
]
