r"""A first QP method, then a fallback: :class:`QPCascade`, and :func:`qp_solver_for` the options' choice.

The default solver of the SQP is ``QPCascade(ActiveSetSolver(), QpsolversSolver("clarabel"))``: most
QPs of an SQP run or an MPC step are close to one whose active rows are known (the previous
iteration's or control step's), and the active-set method solves them exactly in one or a few banded
KKT solves; a QP whose set does not settle goes to the backend, with every bound row. The next QP
starts the first method again, from the working set of the backend's solution: close to its own
solution, the active-set method settles in a few solves even where it could not from a cold start.
"""

from __future__ import annotations

from .active_set import ActiveSetSolver
from .interface import QPData, QPSolution, QPSolver
from .options import SQPOptions
from .qpsolvers_backend import QpsolversSolver
from .status import QPStatus

__all__ = ["QPCascade", "qp_solver_for"]


class QPCascade(QPSolver):
    """``first``, then ``fallback`` for the QPs ``first`` does not settle (module docstring)."""

    def __init__(self, first: QPSolver, fallback: QPSolver) -> None:
        self.first, self.fallback = first, fallback
        self.name = f"{first.name}, then {fallback.name}"

    def begin(self) -> None:
        self.first.begin()
        self.fallback.begin()

    def solve(self, data: QPData) -> QPSolution:
        first = self.first.solve(data)
        if first.status in (QPStatus.SOLVED, QPStatus.REJECTED):
            return first  # a rejected solution says nothing against the method: the caller tries another QP
        return self.fallback.solve(data).after(first)

    def local_solver(self) -> QPSolver | None:
        return self.first.local_solver()

    def global_solver(self) -> QPSolver:
        return self.fallback.global_solver()


def qp_solver_for(options: SQPOptions) -> QPSolver:
    """A fresh QP solver for one SQP solve, as ``options`` choose it: the active-set method for up to
    ``active_set_iterations`` KKT solves, then the backend ``qp_solver``; the backend alone (with bound
    screening) when ``active_set_iterations`` is 0."""
    screening = None if options.active_set_iterations else options.bound_screening
    backend = QpsolversSolver(options.qp_solver, options.qp_options, adaptive_tolerance=options.adaptive_qp_tolerance,
                              screening=screening, check=False)
    if not options.active_set_iterations:
        return backend
    return QPCascade(ActiveSetSolver(options.active_set_iterations), backend)
