r"""The QP-solver interface: :class:`QPData` in, :class:`QPSolution` out, :class:`QPSolver` in between.

The SQP hands every QP method the same data, the structured QP of :mod:`~quadrotor_lib.engine.solver.qp`

.. math::

    \min_{d, s}\ \tfrac12 d^\top H d + q^\top d + \rho\,\mathbf 1^\top s \quad\text{s.t.}\quad
    C d = b,\quad \sigma_r d_{v_r} \le g_r\ (\text{hard}),\quad
    \sigma_r d_{v_r} - s_r \le g_r,\ s_r \ge 0\ (\text{soft}),

with :math:`H` and :math:`C` as value arrays in the structure of :class:`~quadrotor_lib.engine.solver.qp.OCPQP`,
and a working set (the rows expected active). A method is one class with
``solve(data) -> QPSolution`` (:mod:`~quadrotor_lib.engine.solver.active_set`,
:mod:`~quadrotor_lib.engine.solver.qpsolvers_backend`, :mod:`~quadrotor_lib.engine.solver.cascade`,
:mod:`~quadrotor_lib.engine.solver.faults`); it never raises on a QP it cannot solve, it says so in
:attr:`QPSolution.status`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from .qp import OCPQP
from .status import QPStatus

__all__ = ["QPData", "QPSolution", "QPSolver"]


@dataclass(frozen=True, eq=False)
class QPData:
    """One QP as the SQP hands it over (module docstring).

    ``curvature_threshold`` :math:`\\kappa`, when set, asks the solver to reject a step with
    :math:`d^\\top H d < \\kappa \\|d\\|^2` (a Lagrangian Hessian the SQP could not prove convex);
    ``kkt_residual`` is the SQP's, for solvers that adapt their tolerance to it;
    ``time_limit`` is what is left of the SQP's budget (s).
    """

    qp: OCPQP
    hessian: np.ndarray
    jacobian: np.ndarray
    gradient: np.ndarray
    rhs: np.ndarray
    gaps: np.ndarray
    soft_price: float
    working_set: np.ndarray
    curvature_threshold: float | None = None
    kkt_residual: float = np.inf
    time_limit: float | None = None

    @cached_property
    def hessian_csc(self) -> sp.csc_matrix:
        """:math:`H` as a sparse matrix (n_w, n_w)."""
        return self.qp.hessian_csc(self.hessian)

    @cached_property
    def jacobian_csc(self) -> sp.csc_matrix:
        """:math:`C` as a sparse matrix (n_eq, n_w)."""
        return self.qp.constraint_csc(self.jacobian)

    def curvature(self, d: np.ndarray) -> str | None:
        """The reason to reject the step ``d`` by the curvature test, or None when it passes (or is not asked)."""
        if self.curvature_threshold is None:
            return None
        value = float((d * (self.hessian_csc @ d)).sum())  # sums, not BLAS dots (their kernels depend on the CPU)
        return None if value >= self.curvature_threshold * float((d * d).sum()) else f"curvature {value:.1e}"


@dataclass
class QPSolution:
    """What a :class:`QPSolver` returns for one QP.

    ``step`` (:math:`d`), ``lam`` (shape (N+1, nx)), ``z`` (one per bound row, zero for rows left out
    of the QP) and ``slack`` (one per soft row in the QP) are None unless ``status`` is ``SOLVED``
    (an active-set step rejected by the curvature test keeps them). ``active`` flags the rows at
    their bound (for a method that did not settle: those of its last iterate; None for a ``FAILED`` solve
    without an iterate), the next QP's start;
    ``fixed`` the rows an active-set solution holds at their bound; ``crossed`` the rows left out
    that a screened step crossed. The counts add up over the solves behind this solution.
    """

    status: QPStatus
    reason: str
    step: np.ndarray | None = None
    lam: np.ndarray | None = None
    z: np.ndarray | None = None
    slack: np.ndarray | None = None
    active: np.ndarray | None = None
    fixed: np.ndarray | None = None
    crossed: np.ndarray | None = None
    method: str = ""
    rows: int = 0
    solves: int = 0
    kkt_solves: int = 0
    time: float = 0.0
    warnings: list[str] = field(default_factory=list)

    @property
    def solved(self) -> bool:
        """True when ``status`` is ``SOLVED``."""
        return self.status is QPStatus.SOLVED

    def after(self, earlier: QPSolution) -> QPSolution:
        """This solution with the counts, time, warnings and crossed rows of ``earlier`` attempts added."""
        self.solves += earlier.solves
        self.kkt_solves += earlier.kkt_solves
        self.time += earlier.time
        self.warnings = earlier.warnings + self.warnings
        if earlier.crossed is not None:
            self.crossed = earlier.crossed if self.crossed is None else self.crossed | earlier.crossed
        return self


class QPSolver:
    """A QP method: :meth:`solve` is the whole interface; the hooks have no-op defaults.

    :meth:`begin` marks a new SQP subproblem (a cascade decides there whether its first method gets a
    turn); :meth:`local_solver` returns the method that can find a KKT point of an *indefinite* QP
    together with its active set (the active-set method), or None; :meth:`global_solver` the method
    for a QP the local one did not settle, which needs the QP convex on its feasible set (an
    interior-point backend); :meth:`accepted` tells the solver that the SQP took one of its solutions.
    """

    name = "qp"

    def solve(self, data: QPData) -> QPSolution:  # pragma: no cover - interface
        raise NotImplementedError

    def begin(self) -> None:
        """A new subproblem starts."""

    def local_solver(self) -> QPSolver | None:
        """The method for indefinite QPs in this subproblem, or None."""
        return None

    def global_solver(self) -> QPSolver:
        """The method for a QP the local method did not settle (this one, unless it is a cascade)."""
        return self

    def accepted(self, solution: QPSolution) -> None:
        """The SQP took ``solution``."""
