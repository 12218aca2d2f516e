r"""The SQP side of the solver: :func:`solve_sqp` and what it is made of, one job each.

======================  =================================================================
``options``             :class:`SQPOptions`, checked at construction
``inputs``              checks of the guesses and of the shapes the user's callbacks return
``linearization``       :class:`Point` and :class:`Linearization`: the iterate evaluated once
``kkt``                 KKT measures and the scaled (IPOPT-style) convergence test
``hessian``             exact, finite-difference and Gauss-Newton Hessian blocks
``hessian_policy``      :class:`HessianPolicy`: the candidates of one subproblem, inertia correction, damping
``globalization``       the filter and L1-merit line search
``driver``              :func:`solve_sqp`: the loop and its termination
``elastic``             the elastic phase after an infeasible QP: state bounds penalized, then the hard problem
``results``             :class:`SQPIteration`, :class:`SQPResult`
``status``              :class:`SQPStatus`
======================  =================================================================

It reaches the QP side only through :mod:`quadrotor_lib.engine.solver.qp`.
"""

from .driver import solve_sqp
from .options import SQPOptions
from .results import SQPIteration, SQPResult
from .status import SQPStatus

__all__ = ["solve_sqp", "SQPOptions", "SQPIteration", "SQPResult", "SQPStatus"]
