r"""The primal-dual active-set method on the structured KKT system: :class:`ActiveSetSolver`.

The primal-dual active-set method (Hintermüller, Ito & Kunisch 2003, for bound constraints), from
the working set of :class:`~quadrotor_lib.engine.solver.qp.interface.QPData`:

1. **solve the set**: with the active rows fixed at their bound (:math:`\sigma_r d_{v_r} = g_r`) and
   the saturated soft rows priced at :math:`\rho`, solve the equality-constrained KKT system
   :math:`[H, C^\top; C, 0][d; \lambda] = [-q; b]` (:mod:`~quadrotor_lib.engine.solver.qp.kkt_system`); the
   multiplier of an active row is :math:`z_r = -\sigma_r (H d + q + C^\top\lambda)_{v_r}`;
2. **propose changes**: rows the step violates enter, active rows with :math:`z_r < 0` leave, soft
   active rows with :math:`z_r > \rho` saturate (:math:`s_r > 0`, :math:`z_r = \rho`), saturated rows
   whose slack would be negative become active again;
3. **stop** when nothing changes: every row is feasible and every multiplier has its sign, so
   :math:`(d, \lambda, z)` is a KKT point of the QP with *all* bound rows -- its solution when the QP
   is convex (for an indefinite Hessian the caller tests the inertia on :attr:`QPSolution.fixed`).

Safeguards: a row on a state of :math:`x_1` that :math:`u_0` does not reach is never active;
when the rows an iteration adds make the matrix singular (a degenerate set), only the more violated
half enters (a single such row is blocked); after a cycle, one change per iteration; and when
``STALL_LIMIT`` iterations bring no new fewest number of changes, the method stops
(``NOT_SETTLED``), as it does after ``max_iterations`` solves. The steps are compiled with numba
(:mod:`~quadrotor_lib.engine.solver.qp.active_set_steps`); this module sets them up and reads their result.
"""

from __future__ import annotations

import time

import numpy as np

from .active_set_steps import ACTIVE, INACTIVE, SATURATED, SETTLED, BoundRows, Settings, Vectors, iterate
from .interface import QPData, QPEffort, QPSolution, QPSolver
from .kkt_system import REFINEMENTS, determined_rows
from .status import QPStatus

__all__ = ["DEFAULT_ITERATIONS", "STALL_LIMIT", "ActiveSetSolver", "active_set_solve"]

STALL_LIMIT = 10  # iterations without a new fewest number of changes after which the method gives up
DEFAULT_ITERATIONS = 8  # KKT solves before a cascade hands the QP on (to the interior-point method)


class ActiveSetSolver(QPSolver):
    """The active-set method as a :class:`~quadrotor_lib.engine.solver.qp.interface.QPSolver` (module docstring)."""

    name = "active-set"
    finds_kkt_points = True

    def __init__(self, max_iterations: int = DEFAULT_ITERATIONS) -> None:
        self.max_iterations = _budget(max_iterations)

    def solve(self, data: QPData) -> QPSolution:
        t0 = time.perf_counter()
        solution = active_set_solve(data, self.max_iterations)
        reason = data.curvature(solution.step) if solution.solved else None
        if reason is not None:
            solution = solution.rejected(f"active set converged (rejected: {reason})")
        return solution.timed(time.perf_counter() - t0)


def _budget(max_iterations: int) -> int:
    """``max_iterations`` as a number of KKT solves; :class:`ValueError` below one."""
    if int(max_iterations) < 1:
        raise ValueError(f"max_iterations must be a positive number of KKT solves, got {max_iterations}")
    return int(max_iterations)


def _start_state(data: QPData, determined: np.ndarray) -> np.ndarray:
    """The working set as a row state; a row on both bounds of a variable is left out."""
    qp = data.qp
    start = data.working_set & ~determined
    both = np.bincount(qp.bound_var[start], minlength=qp.n_w) > 1
    return np.where(start & ~both[qp.bound_var], ACTIVE, INACTIVE).astype(np.int8)


def active_set_solve(data: QPData, max_iterations: int) -> QPSolution:
    """Primal-dual active-set iterations on the QP ``data`` from its working set (module docstring), at most
    ``max_iterations`` KKT solves. ``SOLVED`` or ``NOT_SETTLED``; never raises on a singular set."""
    qp, kkt = data.qp, data.qp.kkt
    max_iterations = _budget(max_iterations)
    m = kkt.assemble(data.hessian, data.jacobian)
    determined = determined_rows(qp, data.jacobian)
    rhs_scale = np.abs(data.rhs).max(initial=0.0)
    gradient, rhs, gaps = (np.ascontiguousarray(v, dtype=float) for v in (data.gradient, data.rhs, data.gaps))
    vectors = Vectors(kkt.stacked(-gradient, rhs), gradient, rhs, kkt.pos_w, kkt.pos_lam)
    rows = BoundRows(kkt.pos_w[qp.bound_var], qp.bound_var, np.asarray(qp.bound_sign, dtype=float), qp.bound_soft,
                     gaps, 1e-9 * (1.0 + qp.bound_scale), np.asarray(qp.bound_scale, dtype=float), determined)
    scalars = Settings(m.penalty(), 1.0 + np.abs(data.gradient).max(initial=0.0) + rhs_scale,
                       float(data.soft_price), REFINEMENTS, max_iterations, STALL_LIMIT)
    code, it, state, x, z, excess, held = iterate(m, vectors, rows, scalars, _start_state(data, determined))
    if code != SETTLED:
        return QPSolution(QPStatus.NOT_SETTLED, "active set not settled", active=held, method="active-set",
                          rows=int(held.sum()), effort=QPEffort(kkt_solves=it))
    soft, rho = qp.bound_soft, data.soft_price
    z = np.where(soft, np.clip(z, 0.0, rho), np.maximum(z, 0.0))
    slack = np.where(state == SATURATED, np.maximum(excess, 0.0), 0.0)[soft] if soft.any() else np.zeros(0)
    active = state != INACTIVE
    return QPSolution(QPStatus.SOLVED, "active set converged", x[kkt.pos_w], x[kkt.pos_lam].reshape(qp.N + 1, qp.nx),
                      z, slack, active=active, fixed=state == ACTIVE, method="active-set", rows=int(active.sum()),
                      effort=QPEffort(kkt_solves=it))
