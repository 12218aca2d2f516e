r"""The problem at an iterate, evaluated once: :class:`Point` (values) and :class:`Linearization` (derivatives).

At :math:`w = (x_0, u_0, \dots, x_N)` a :class:`Point` holds the defects
:math:`c(w) = [x_0 - \hat x_0;\ x_{k+1} - F(x_k, u_k)]`, the objective :math:`J(w)` and the hard-bound
violation, so that the violation :math:`\theta(w) = \|c(w)\|_1 + \|\text{hard bound violation}\|_1`
of the line search is read, not recomputed. A :class:`Linearization` adds, with the multipliers
:math:`(\lambda, z)`, the Jacobians :math:`A_k, B_k`, the values of the equality Jacobian
:math:`C` in :class:`~quadrotor_lib.engine.solver.qp.OCPQP`'s structure, the gradient :math:`\nabla J`, the
bound gaps and the KKT measures of :mod:`~quadrotor_lib.engine.solver.sqp.kkt` with the dual residual
:math:`\nabla J + C^\top \lambda + \sum_r \sigma_r z_r e_{v_r}`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ...ocp import OptimalControlProblem
from ..qp import OCPQP
from .hessian import jacobians_with_differences, lagrangian_blocks
from .kkt import KKTMeasures, kkt_measures

__all__ = ["Linearization", "Point", "evaluate", "linearize"]


@dataclass
class Point:
    """An iterate and its values (a trial point of the line search is one too)."""

    w: np.ndarray
    X: np.ndarray
    U: np.ndarray
    defects: np.ndarray
    cost: float
    violation: np.ndarray  # of the hard bound rows

    @cached_property
    def theta(self) -> float:
        """:math:`\\theta(w)`: L1 norm of the dynamics defects and of the hard-bound violation (computed once)."""
        return float(np.abs(self.defects).sum() + self.violation.sum())

    def merit(self, penalty: float) -> float:
        """The L1 merit :math:`\\phi_\\mu(w) = J(w) + \\mu\\,\\theta(w)`."""
        return self.cost + penalty * self.theta

    @property
    def finite(self) -> bool:
        return bool(np.all(np.isfinite(self.defects)) and np.isfinite(self.cost))


def evaluate(problem: OptimalControlProblem, qp: OCPQP, w: np.ndarray) -> Point:
    """The :class:`Point` at ``w`` (one call of the user's dynamics)."""
    X, U = qp.unpack(w)
    return Point(w, X, U, problem.dynamics_defects(X, U), problem.objective(X, U), qp.hard_violation(w))


@dataclass
class Linearization:
    """The iterate ``point`` with multipliers ``lam`` (N+1, nx), ``z`` (n_bounds,) and its derivatives."""

    point: Point
    lam: np.ndarray
    z: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    gradient: np.ndarray
    gaps: np.ndarray
    rho: float  # price of a soft row's slack (0: none)
    kkt: KKTMeasures
    differences: tuple | None = None  # Jacobians at the finite-difference points, when evaluated

    @property
    def defects(self) -> np.ndarray:
        return self.point.defects

    def blocks(self, problem: OptimalControlProblem, kind: str) -> np.ndarray:
        """Stage blocks of the QP Hessian of ``kind`` at this iterate."""
        X, U = self.point.X, self.point.U
        return lagrangian_blocks(kind, problem, X, U, self.lam, A=self.A, B=self.B, differences=self.differences)


def linearize(problem: OptimalControlProblem, qp: OCPQP, point: Point, lam: np.ndarray, z: np.ndarray, *,
              differences: bool, multiplier_scale: float) -> Linearization:
    """The :class:`Linearization` at ``point``; ``differences``: also evaluate the Jacobians at the points of
    the finite-difference Hessian (one vectorized call)."""
    X, U = point.X, point.U
    if differences:
        A, B, diff = jacobians_with_differences(problem, X[:-1], U)
    else:
        (A, B), diff = problem.dynamics_jacobians(X[:-1], U), None
    gradient = qp.pack(*problem.cost.gradient(X, U))
    gaps = qp.bound_gaps(point.w)
    rho = problem.state_bound_penalty or 0.0
    dual = gradient + qp.constraint_transpose_product(A, B, lam) + qp.bound_multipliers(z)
    kkt = kkt_measures(point.defects, point.violation, dual, lam, z, gaps=gaps, soft=qp.bound_soft, rho_soft=rho,
                       s_max=multiplier_scale)
    return Linearization(point, lam, z, A, B, qp.constraint_values(A, B), gradient, gaps, rho, kkt, diff)
