r"""The QP side of the solver: the structured QP of an SQP iteration and the methods that solve it.

Everything the SQP side (:mod:`~quadrotor_lib.engine.solver.sqp`) uses is imported from here; the modules
below are this package's own business. One job each:

======================  =================================================================
``ocp_qp``              :class:`OCPQP`: variable and bound-row layout, QP assembly, working sets
``interface``           :class:`QPData`, :class:`QPSolution`, :class:`QPEffort`, :class:`QPSolver`
``status``              :class:`QPStatus`
``kkt_system``          the KKT algebra: stage blocks, Riccati factorization, KKT order, fixed-variable penalty
``riccati``             the Riccati recursion on the KKT system (numba kernels: factor, solve_kkt, matvec)
``convexification``     Riccati convexification and the inertia tests (Riccati pivots)
``active_set``          :class:`ActiveSetSolver`: the primal-dual active-set method
``active_set_steps``    its steps (solve the set, propose, advance), compiled with numba
``interior_point``      :class:`InteriorPointSolver`: Mehrotra's method on the Riccati recursion
``qpsolvers_backend``   :class:`QpsolversSolver`: any qpsolvers backend and the checks of its settings
``cascade``             :class:`QPCascade` (a first method, then a fallback it polishes); :func:`load_kernels`
``registry``            :func:`make_qp_solver`: the methods by name
``faults``              fault injection: a wrapping solver failing a seeded fraction of the QPs
======================  =================================================================

A new method is one module with a :class:`QPSolver` subclass and one line in :data:`QP_METHODS`.
"""

from .active_set import ActiveSetSolver
from .cascade import QPCascade, load_kernels
from .convexification import ActiveSetInertia, Convexified, convexify, has_negative_eigenvalue, shifted
from .faults import random_qp_failures, with_faults
from .interface import QPData, QPEffort, QPSolution, QPSolver
from .interior_point import InteriorPointSolver
from .kkt_system import determined_rows
from .ocp_qp import OCPQP
from .qpsolvers_backend import BACKEND_DEFAULT_OPTIONS, QpsolversSolver
from .registry import QP_METHODS, make_qp_solver, qp_method_names
from .status import QPStatus

__all__ = [
    "OCPQP",
    "QPData",
    "QPEffort",
    "QPSolution",
    "QPSolver",
    "QPStatus",
    "ActiveSetSolver",
    "InteriorPointSolver",
    "QpsolversSolver",
    "QPCascade",
    "QP_METHODS",
    "make_qp_solver",
    "qp_method_names",
    "load_kernels",
    "random_qp_failures",
    "with_faults",
    "BACKEND_DEFAULT_OPTIONS",
    "ActiveSetInertia",
    "Convexified",
    "convexify",
    "has_negative_eigenvalue",
    "shifted",
    "determined_rows",
]
