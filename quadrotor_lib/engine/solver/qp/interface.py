r"""The QP-solver interface: :class:`QPData` in, :class:`QPSolution` out, :class:`QPSolver` in between.

The SQP hands every QP method the same data, the structured QP of :mod:`~quadrotor_lib.engine.solver.qp`

.. math::

    \min_{d, s}\ \tfrac12 d^\top H d + q^\top d + \rho\,\mathbf 1^\top s \quad\text{s.t.}\quad
    C d = b,\quad \sigma_r d_{v_r} \le g_r\ (\text{hard}),\quad
    \sigma_r d_{v_r} - s_r \le g_r,\ s_r \ge 0\ (\text{soft}),

with :math:`H` and :math:`C` as value arrays in the structure of :class:`~quadrotor_lib.engine.solver.qp.OCPQP`,
and a working set (the rows expected active). A method is one class with
``solve(data) -> QPSolution`` (:mod:`~quadrotor_lib.engine.solver.qp.active_set`,
:mod:`~quadrotor_lib.engine.solver.qp.qpsolvers_backend`, :mod:`~quadrotor_lib.engine.solver.qp.cascade`,
:mod:`~quadrotor_lib.engine.solver.qp.faults`); it never raises on a QP it cannot solve, it says so in
:attr:`QPSolution.status`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from .ocp_qp import OCPQP
from .status import QPStatus

__all__ = ["QPData", "QPEffort", "QPSolution", "QPSolver"]


@dataclass(frozen=True, eq=False)
class QPData:
    """One QP as the SQP hands it over (module docstring).

    ``curvature_threshold`` :math:`\\kappa`, when set, asks the solver to reject a step with
    :math:`d^\\top H d < \\kappa \\|d\\|^2` (a Lagrangian Hessian the SQP could not prove convex);
    ``kkt_residual`` is the SQP's, for solvers that adapt their tolerance to it;
    ``time_limit`` is what is left of the SQP's budget (s);
    ``indefinite`` says that :math:`H` may be indefinite on the feasible set: what is asked for is then a
    KKT point with its active set (:attr:`QPSolution.fixed`), whose inertia the caller tests, and only a
    method that :attr:`~QPSolver.finds_kkt_points` tries it; ``local_tried`` says that such a method has had
    its turn on this QP (its point was not usable), so a cascade hands it straight to its methods for convex
    QPs, without a polish.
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
    indefinite: bool = False
    local_tried: bool = False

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


@dataclass(frozen=True)
class QPEffort:
    """What solving took: backend ``solves``, ``kkt_solves`` (of the structured methods) and ``time`` (s).
    Efforts add up (``a + b``)."""

    solves: int = 0
    kkt_solves: int = 0
    time: float = 0.0

    def __add__(self, other: QPEffort) -> QPEffort:
        return QPEffort(self.solves + other.solves, self.kkt_solves + other.kkt_solves, self.time + other.time)


@dataclass(frozen=True, eq=False)
class QPSolution:
    """What a :class:`QPSolver` returns for one QP (frozen: :func:`dataclasses.replace` makes a changed copy).

    ``step`` (:math:`d`), ``lam`` (shape (N+1, nx)), ``z`` (one per bound row) and ``slack`` (one per
    soft row) are None unless ``status`` is ``SOLVED`` (an active-set step rejected by the curvature
    test keeps them). ``active`` flags the rows at their bound (for a method that did not settle:
    those of its last iterate; None for a ``FAILED`` solve without an iterate), the next QP's start;
    ``fixed`` the rows an active-set solution holds at their bound; ``rows`` the number of bound rows
    the method saw or held; ``effort`` adds up over the solves behind this solution.
    """

    status: QPStatus
    reason: str
    step: np.ndarray | None = None
    lam: np.ndarray | None = None
    z: np.ndarray | None = None
    slack: np.ndarray | None = None
    active: np.ndarray | None = None
    fixed: np.ndarray | None = None
    method: str = ""
    rows: int = 0
    effort: QPEffort = field(default_factory=QPEffort)
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "warnings", tuple(self.warnings))  # a user's method may return a list

    @property
    def solved(self) -> bool:
        """True when ``status`` is ``SOLVED``."""
        return self.status is QPStatus.SOLVED

    def after(self, earlier: QPSolution) -> QPSolution:
        """This solution with the effort and warnings of ``earlier`` attempts added."""
        return replace(self, effort=earlier.effort + self.effort, warnings=earlier.warnings + self.warnings)

    def rejected(self, reason: str) -> QPSolution:
        """This solution with status ``REJECTED`` (when it was ``SOLVED``) and the ``reason``."""
        return replace(self, status=QPStatus.REJECTED if self.solved else self.status, reason=reason)

    def timed(self, seconds: float) -> QPSolution:
        """This solution with ``effort.time`` set to ``seconds``."""
        return replace(self, effort=replace(self.effort, time=seconds))


class QPSolver:
    """A QP method: :meth:`solve` is the whole interface.

    :attr:`finds_kkt_points` states that the method can return a KKT point of a QP whose Hessian is
    indefinite, with its active set (the active-set method); a method without it (an interior-point
    method, a qpsolvers backend, the user's own by default) is never handed an ``indefinite`` QP.
    """

    name = "qp"
    finds_kkt_points = False

    def solve(self, data: QPData) -> QPSolution:  # pragma: no cover - interface
        raise NotImplementedError
