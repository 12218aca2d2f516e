r"""Records of an SQP solve: one :class:`SQPIteration` per iteration and the :class:`SQPResult`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .status import SQPStatus

__all__ = ["SQPIteration", "SQPResult"]


@dataclass
class SQPIteration:
    r"""Statistics of one SQP iteration, measured at the iterate the QP was built on.

    Attributes
    ----------
    iteration : int
        Index, from 0.
    cost, merit : float
        Objective and L1 merit :math:`\phi_\mu` at the iterate.
    primal_infeasibility, stationarity, complementarity, kkt_residual : float
        Unscaled KKT measures (inf-norms) at the iterate; ``kkt_residual`` is their maximum.
    dual_scale, complementarity_scale : float
        IPOPT's :math:`s_d, s_c \ge 1` (see :class:`~quadrotor_lib.engine.solver.SQPOptions`);
        the convergence test divides stationarity and complementarity by them.
    step_norm, step_length : float
        :math:`\|d\|_\infty` of the QP step (NaN when no QP was solved) and the accepted
        step length :math:`\alpha`.
    penalty : float
        Merit penalty :math:`\mu`.
    qp_status : str
        Backend status of the last QP of the iteration (with the reason of a rejection), or
        ``"active set converged"`` when the active-set path solved it.
    qp_solves, qp_rows : int
        Backend QP solves, and bound rows in the last QP: the rows sent to the backend, or
        the rows at their bound in the active-set solution.
    kkt_solves : int
        KKT factorizations of the active-set and interior-point methods
        (:mod:`~quadrotor_lib.engine.solver.qp.active_set`, :mod:`~quadrotor_lib.engine.solver.qp.interior_point`).
    active_set : bool
        True when the accepted step came from the active-set path (no backend call).
    hessian : str
        Hessian of the accepted step: ``"exact"``, ``"finite-difference"``, ``"gauss-newton"`` or
        ``"positive-curvature"`` (Gauss-Newton plus the positive part of the dynamics' curvature).
    hessian_fallback : bool
        True when the Lagrangian Hessian was asked for but a fallback (Gauss-Newton or
        positive-curvature, :mod:`~quadrotor_lib.engine.solver.sqp.hessian_policy`) was used.
    inertia_delta : float
        Regularization :math:`\delta` of the accepted step's Hessian :math:`H + \delta I`
        (0 when none was needed).
    convexified : bool
        True when the QP was sent in the convexified form of
        :mod:`~quadrotor_lib.engine.solver.qp.convexification` (same step, positive semidefinite blocks).
    qp_warnings : list of str
        Warnings the backend emitted during this iteration's QP solves.
    qp_time : float
        *Feedback* time (s): the QP solves (active-set iterations and backend calls).
    assembly_time : float
        *Preparation* time (s): evaluation of the dynamics, Jacobians and Hessian,
        KKT measures, assembly of the QP data.
    line_search_time : float
        Line search (s).
    damping : float
        Levenberg-Marquardt term :math:`\\mu` on the Lagrangian Hessian of the step (0: none).
    relaxation : float
        Share :math:`\\tau` of the defects the QP was asked to remove (1; less after an inconsistent
        linearization).
    """

    iteration: int
    cost: float
    merit: float
    primal_infeasibility: float
    stationarity: float
    complementarity: float
    kkt_residual: float
    step_norm: float
    step_length: float
    penalty: float
    qp_status: str
    qp_solves: int
    qp_rows: int
    hessian_fallback: bool
    qp_time: float
    assembly_time: float
    line_search_time: float
    hessian: str = "gauss-newton"
    inertia_delta: float = 0.0
    convexified: bool = False
    dual_scale: float = 1.0
    complementarity_scale: float = 1.0
    qp_warnings: list[str] = field(default_factory=list)
    kkt_solves: int = 0
    active_set: bool = False
    damping: float = 0.0
    relaxation: float = 1.0


@dataclass
class SQPResult:
    r"""Outcome of :func:`~quadrotor_lib.engine.solver.solve_sqp`.

    Attributes
    ----------
    states, controls : ndarray
        Final iterate, shapes (N+1, nx) and (N, nu).
    status : SQPStatus
        Why the solver stopped (a :class:`str` enum, e.g. ``"converged"``).
    message : str
        Human-readable detail of the status.
    iterations : int
        Number of SQP iterations (steps taken from a solved QP).
    cost : float
        Objective at the final iterate.
    primal_infeasibility, stationarity, complementarity : float
        Unscaled KKT measures (inf-norms) at the final iterate and multipliers:
        dynamics defects and bound violation; :math:`\|\nabla J + \nabla c\,\lambda + G^\top z\|_\infty`;
        :math:`\|z \circ g\|_\infty` with :math:`g` the bound gaps. With
        ``SQPOptions(final_kkt_measures=False)`` and a stop at ``max_iterations`` the last two
        are NaN (not evaluated; the scalings below are then 1).
    kkt_residual : float
        The largest of the three.
    dual_scale, complementarity_scale : float
        The scalings :math:`s_d, s_c` of the final convergence test.
    costates : ndarray, shape (N+1, nx)
        Multipliers of :math:`x_0 = \hat x_0` and of the dynamics.
    state_bound_multipliers, control_bound_multipliers : ndarray
        Bound multipliers, shapes (N+1, nx) and (N, nu); positive where an upper bound
        is active, negative where a lower bound is.
    history : list of SQPIteration
    solve_time : float
        Wall time of the whole call in s.
    qp_solver : str
        The qpsolvers backend used.
    working_set : ndarray of bool, shape (n_bounds,)
        Bound rows of :class:`~quadrotor_lib.engine.solver.OCPQP` (row layout documented there)
        that were in the last QP or are active or violated at the returned point; pass it
        (shifted with :meth:`OCPQP.shift_working_set`) as ``working_set=`` to the next solve.
    final_iterate_is_new : bool
        True when the returned iterate is not the one of the last :attr:`history` entry (its step
        was taken, or no iteration ran): the final measures above are then those of a point the
        history does not hold.
    elastic_penalty : float or None
        The price :math:`\rho` of the elastic phase's penalized solve the result comes from (or, after the
        hard phase, started from; :mod:`~quadrotor_lib.engine.solver.sqp.elastic`); None when the elastic phase did not
        run. :attr:`history` then holds every phase's iterations, and :attr:`cost` and
        :attr:`primal_infeasibility` are those of the user's problem (the bound violation included).
    """

    states: np.ndarray
    controls: np.ndarray
    status: SQPStatus
    message: str
    iterations: int
    cost: float
    primal_infeasibility: float
    stationarity: float
    complementarity: float
    kkt_residual: float
    costates: np.ndarray
    state_bound_multipliers: np.ndarray
    control_bound_multipliers: np.ndarray
    history: list[SQPIteration]
    solve_time: float
    qp_solver: str = "clarabel"
    working_set: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    dual_scale: float = 1.0
    complementarity_scale: float = 1.0
    final_iterate_is_new: bool = True
    elastic_penalty: float | None = None

    @property
    def converged(self) -> bool:
        """True when the (scaled) KKT tolerances are met: status ``CONVERGED``."""
        return self.status is SQPStatus.CONVERGED

    @property
    def success(self) -> bool:
        """True for ``CONVERGED`` or ``ACCEPTABLE``."""
        return self.status.success

    @property
    def preparation_time(self) -> float:
        """Total preparation time (s): linearization and QP assembly, over all iterations."""
        return float(self.history_array("assembly_time").sum())

    @property
    def feedback_time(self) -> float:
        """Total feedback time (s): the QP solves (active-set iterations, backend calls), over all iterations."""
        return float(self.history_array("qp_time").sum())

    @property
    def qp_warnings(self) -> list[str]:
        """All backend warnings of the solve, in order."""
        return [w for it in self.history for w in it.qp_warnings]

    def history_array(self, name: str) -> np.ndarray:
        """One statistic of :attr:`history` as an array, e.g. ``history_array("qp_time")``."""
        return np.array([getattr(it, name) for it in self.history], dtype=float)

    def time_breakdown(self) -> dict[str, float]:
        """Total time spent in QP solves, QP assembly, line search and elsewhere (s)."""
        qp, asm = self.feedback_time, self.preparation_time
        ls = float(self.history_array("line_search_time").sum())
        return {"qp": qp, "assembly": asm, "line_search": ls, "other": max(0.0, self.solve_time - qp - asm - ls)}

    def __repr__(self) -> str:
        return (
            f"SQPResult(status={str(self.status)!r}, iterations={self.iterations}, cost={self.cost:.6g}, "
            f"primal_infeasibility={self.primal_infeasibility:.2e}, stationarity={self.stationarity:.2e})"
        )
