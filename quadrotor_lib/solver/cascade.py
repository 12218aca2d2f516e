r"""A first QP method, then a fallback: :class:`QPCascade`, and :func:`qp_solver_for` the options' choice.

The default solver of the SQP is ``QPCascade(ActiveSetSolver(), QPCascade(InteriorPointSolver(),
QpsolversSolver("clarabel")))``: most QPs of an SQP run or an MPC step are close to one whose active
rows are known (the previous iteration's or control step's), and the active-set method solves them
exactly in one or a few KKT solves; a QP whose set does not settle goes to the interior-point method
(one Riccati factorization per iteration, however many rows are active), and a QP that one does not
solve either to the backend, with every bound row. The first method then *polishes* the fallback's
solution: started from its active rows it settles in a solve or two, on the exact solution of that set
(an interior-point method stops at a tolerance). The next QP starts the first method again, from the
working set of the last solution.
"""

from __future__ import annotations

from dataclasses import replace

from .active_set import ActiveSetSolver
from .interface import QPData, QPSolution, QPSolver
from .interior_point import InteriorPointSolver
from .options import SQPOptions
from .qpsolvers_backend import QpsolversSolver
from .status import QPStatus

__all__ = ["QPCascade", "qp_solver_for"]


class QPCascade(QPSolver):
    """``first``, then ``fallback`` for the QPs ``first`` does not settle, whose solution ``first`` then
    polishes (when ``polish``; module docstring)."""

    def __init__(self, first: QPSolver, fallback: QPSolver, *, polish: bool = False) -> None:
        self.first, self.fallback, self.polish = first, fallback, polish
        self.name = f"{first.name}, then {fallback.name}"

    def begin(self) -> None:
        self.first.begin()
        self.fallback.begin()

    def solve(self, data: QPData) -> QPSolution:
        first = self.first.solve(data)
        if first.status in (QPStatus.SOLVED, QPStatus.REJECTED):
            return first  # a rejected solution says nothing against the method: the caller tries another QP
        solution = self.fallback.solve(data).after(first)
        if self.polish and solution.solved:
            polished = self.first.solve(replace(data, working_set=solution.active))
            if polished.solved:
                polished.method, polished.rows = solution.method, solution.rows
                polished.reason = f"{solution.reason}, polished by {self.first.name}"
                return polished.after(solution)
            solution.after(polished)
        return solution

    def local_solver(self) -> QPSolver | None:
        return self.first.local_solver()

    def global_solver(self) -> QPSolver:
        return self.fallback if isinstance(self.fallback, QPCascade) else self.fallback.global_solver()


def qp_solver_for(options: SQPOptions) -> QPSolver:
    """A fresh QP solver for one SQP solve, as ``options`` choose it: the active-set method for up to
    ``active_set_iterations`` KKT solves, then the interior-point method for up to
    ``interior_point_iterations`` iterations (none when 0), then the backend ``qp_solver``; the backend
    alone (with bound screening) when ``active_set_iterations`` is 0."""
    screening = None if options.active_set_iterations else options.bound_screening
    backend = QpsolversSolver(options.qp_solver, options.qp_options, adaptive_tolerance=options.adaptive_qp_tolerance,
                              screening=screening, check=False)
    if not options.active_set_iterations:
        return backend
    if options.interior_point_iterations:
        backend = QPCascade(InteriorPointSolver(options.interior_point_iterations), backend)
    return QPCascade(ActiveSetSolver(options.active_set_iterations), backend, polish=True)
