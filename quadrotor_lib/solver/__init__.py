r"""A sparse, globalized SQP solver for :class:`~quadrotor_lib.ocp.OptimalControlProblem`.

Each iteration solves one structured QP (:class:`OCPQP`) -- by primal-dual active-set
iterations on its banded KKT system, or, when the active set does not settle, through
:func:`qpsolvers.solve_problem` (Clarabel by default, any qpsolvers backend by name) -- and
takes a merit-line-search step. Modules, one job each:

=================  =====================================================================
``options``        :class:`SQPOptions`, checked at construction
``status``         :class:`SQPStatus`, the termination status (a ``str`` enum)
``results``        :class:`SQPIteration`, :class:`SQPResult` (final KKT measures, timing)
``errors``         :class:`SQPError`, :class:`InvalidOptionError`, :class:`InvalidInputError`
``qp``             :class:`OCPQP`: variable and bound-row layout, QP assembly, working sets
``hessian``        exact, finite-difference and Gauss-Newton Hessian blocks
``convexify``      Riccati inertia test and sparsity-preserving convexification
``kkt``            KKT measures and the scaled (IPOPT-style) convergence test
``active_set``     primal-dual active-set QP solve on the banded KKT system (LAPACK)
``backend``        qpsolvers glue: option checks, backend defaults, the guarded call
``subproblem``     one QP: active set, bound screening, curvature test, inertia correction
``faults``         fault injection: a seeded fraction of the QP solves fails
``inputs``         checks of the guesses and of the shapes the user's callbacks return
``driver``         :func:`solve_sqp`: the iteration, line search, termination
=================  =====================================================================
"""

from .driver import solve_sqp
from .errors import InvalidInputError, InvalidOptionError, SQPError
from .options import SQPOptions
from .qp import OCPQP
from .qpsolvers_backend import BACKEND_DEFAULT_OPTIONS
from .results import SQPIteration, SQPResult
from .status import SQPStatus

__all__ = [
    "solve_sqp",
    "SQPOptions",
    "SQPStatus",
    "SQPIteration",
    "SQPResult",
    "OCPQP",
    "SQPError",
    "InvalidOptionError",
    "InvalidInputError",
    "BACKEND_DEFAULT_OPTIONS",
]
