r"""A sparse, globalized SQP solver for :class:`~quadrotor_lib.engine.ocp.OptimalControlProblem`.

:func:`solve_sqp` linearizes the problem once per iterate, solves one structured QP through a
:class:`~quadrotor_lib.engine.solver.qp.interface.QPSolver` (by default the active-set method on the KKT system,
factored by a Riccati recursion; when the active set does not settle, an interior-point method on the
same recursion, then Clarabel through qpsolvers; any qpsolvers backend by name) with the Hessian
safeguards of a Lagrangian Hessian, and takes a filter line-search step.
Two sides, each a package with its own table of modules:

======================  =================================================================
``qp``                  the structured QP (:class:`OCPQP`), the interface :class:`QPSolver`
                        (``solve(QPData) -> QPSolution``), its methods and their registry
                        (:func:`make_qp_solver`), fault injection
``sqp``                 :func:`solve_sqp`: options, linearization, Hessian policy, line search,
                        elastic phase, results; it sees the QP side only through ``qp``'s names
``errors``              :class:`SQPError`, :class:`InvalidOptionError`, :class:`InvalidInputError`
======================  =================================================================
"""

from .errors import InvalidInputError, InvalidOptionError, SQPError
from .qp import (
    BACKEND_DEFAULT_OPTIONS,
    OCPQP,
    QP_METHODS,
    QPData,
    QPEffort,
    QPSolution,
    QPSolver,
    QPStatus,
    make_qp_solver,
    qp_method_names,
)
from .sqp import SQPIteration, SQPOptions, SQPResult, SQPStatus, solve_sqp

__all__ = [
    "solve_sqp",
    "SQPOptions",
    "SQPStatus",
    "SQPIteration",
    "SQPResult",
    "OCPQP",
    "QPData",
    "QPSolution",
    "QPEffort",
    "QPSolver",
    "make_qp_solver",
    "QP_METHODS",
    "qp_method_names",
    "QPStatus",
    "SQPError",
    "InvalidOptionError",
    "InvalidInputError",
    "BACKEND_DEFAULT_OPTIONS",
]
