r"""A first QP method, then a fallback: :class:`QPCascade`; :func:`load_kernels` compiles the methods' kernels.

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
from functools import cache

import numpy as np

from ...ocp import OptimalControlProblem
from .active_set import ActiveSetSolver
from .convexification import has_negative_eigenvalue
from .interface import QPData, QPSolution, QPSolver
from .interior_point import InteriorPointSolver
from .ocp_qp import OCPQP
from .status import QPStatus

__all__ = ["QPCascade", "load_kernels"]


class QPCascade(QPSolver):
    """``first``, then ``fallback`` for the QPs ``first`` does not settle, whose solution ``first`` then
    polishes (when ``polish``; module docstring)."""

    def __init__(self, first: QPSolver, fallback: QPSolver, *, polish: bool = False) -> None:
        self.first, self.fallback, self.polish = first, fallback, polish
        self.name = f"{first.name}, then {fallback.name}"

    @property
    def finds_kkt_points(self) -> bool:  # type: ignore[override]
        return self.first.finds_kkt_points  # the first method has its turn on every QP

    def solve(self, data: QPData) -> QPSolution:
        if data.indefinite:  # a KKT point with its active set: the first method's (it finds one)
            return self.first.solve(data)
        if data.local_tried and self.first.finds_kkt_points:  # it had its turn: neither a turn nor a polish
            return self.fallback.solve(data)
        first = self.first.solve(data)
        if first.status in (QPStatus.SOLVED, QPStatus.REJECTED):
            return first  # a rejected solution says nothing against the method: the caller tries another QP
        solution = self.fallback.solve(data).after(first)
        if self.polish and solution.solved:
            polished = self.first.solve(replace(data, working_set=solution.active))
            if polished.solved:
                return replace(polished, method=solution.method, rows=solution.rows,
                               reason=f"{solution.reason}, polished by {self.first.name}").after(solution)
            solution = solution.after(polished)
        return solution


@cache
def load_kernels() -> None:
    """Solve a two-stage QP with hard and soft bound rows once by the active-set and the interior-point
    methods, and test its stage blocks for a negative eigenvalue: the numba kernels they call are loaded
    (compiled at their first use ever), so that no later solve pays for it. A real-time controller calls it
    at construction; later calls return at once."""
    problem = OptimalControlProblem(
        horizon=2, x0=np.array([0.0, 1.0]), dynamics=lambda X, U: X + U @ np.array([[0.0, 1.0]]),
        dynamics_jacobians=lambda X, U: (np.tile(np.eye(2), (len(X), 1, 1)), np.tile([[0.0], [1.0]], (len(X), 1, 1))),
        Q=np.eye(2), R=np.eye(1), Q_terminal=np.eye(2), x_ref=np.zeros(2), u_ref=np.zeros(1), u_min=[-0.5], u_max=[0.5],
        x_min=[-np.inf, 0.8], state_bound_penalty=10.0)
    qp = OCPQP(problem)
    X, U = problem.rollout(np.zeros((2, 1))), np.zeros((2, 1))
    A, B = problem.dynamics_jacobians(X[:-1], U)
    data = QPData(qp, qp.hessian_values(problem, problem.cost.stage_blocks()), qp.constraint_values(A, B),
                  qp.pack(*problem.cost.gradient(X, U)), -problem.dynamics_defects(X, U).ravel(),
                  qp.bound_gaps(qp.pack(X, U)), 10.0, np.zeros(qp.n_bounds, dtype=bool))
    ActiveSetSolver().solve(data)
    InteriorPointSolver().solve(data)
    has_negative_eigenvalue(problem.cost.stage_blocks())
