r"""The primal-dual active-set method on the structured KKT system: :class:`ActiveSetSolver`.

The primal-dual active-set method (Hintermüller, Ito & Kunisch 2003, for bound constraints), from
the working set of :class:`~quadrotor_lib.solver.interface.QPData`:

1. **solve the set**: with the active rows fixed at their bound (:math:`\sigma_r d_{v_r} = g_r`) and
   the saturated soft rows priced at :math:`\rho`, solve the equality-constrained KKT system
   :math:`[H, C^\top; C, 0][d; \lambda] = [-q; b]` (:mod:`~quadrotor_lib.solver.kkt_system`); the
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
(``NOT_SETTLED``), as it does after ``max_iterations`` solves.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .interface import QPData, QPSolution, QPSolver
from .kkt_system import KKTMatrix, KKTSystem, determined_rows, kkt_system, residual_test
from .status import QPStatus

__all__ = ["DEFAULT_ITERATIONS", "STALL_LIMIT", "ActiveSetSolver", "active_set_solve"]

_INACTIVE, _ACTIVE, _SATURATED = 0, 1, 2
_NO_INDEX = np.zeros(0, dtype=np.intp)
_NO_ROWS = np.zeros(0, dtype=bool)  # the saturated mask of a QP without soft rows (never indexed into)
STALL_LIMIT = 10  # iterations without a new fewest number of changes after which the method gives up
DEFAULT_ITERATIONS = 8  # KKT solves before a cascade hands the QP on (to the interior-point method)


class ActiveSetSolver(QPSolver):
    """The active-set method as a :class:`~quadrotor_lib.solver.interface.QPSolver` (module docstring)."""

    name = "active-set"

    def __init__(self, max_iterations: int = DEFAULT_ITERATIONS) -> None:
        self.max_iterations = int(max_iterations)

    def solve(self, data: QPData) -> QPSolution:
        t0 = time.perf_counter()
        solution = active_set_solve(data, self.max_iterations)
        if solution.solved:
            reason = data.curvature(solution.step)
            if reason is not None:
                solution.status, solution.reason = QPStatus.REJECTED, f"active set converged (rejected: {reason})"
        solution.time = time.perf_counter() - t0
        return solution

    def local_solver(self) -> QPSolver:
        return self


@dataclass
class _Setup:
    """What the iterations share: the KKT matrix, the scales and the row data of one QP."""

    data: QPData
    kkt: KKTSystem
    matrix: KKTMatrix
    penalty: float
    determined: np.ndarray
    q_scale: float
    base: np.ndarray
    row_pos: np.ndarray
    sign_gaps: np.ndarray
    tol_primal: np.ndarray

    @classmethod
    def of(cls, data: QPData) -> _Setup:
        qp, kkt = data.qp, kkt_system(data.qp)
        matrix = kkt.assemble(data.hessian, data.jacobian)
        b_max = np.abs(data.rhs).max(initial=0.0)
        return cls(data, kkt, matrix, matrix.penalty(), determined_rows(qp, data.jacobian),
                   1.0 + np.abs(data.gradient).max(initial=0.0) + b_max, kkt.stacked(-data.gradient, data.rhs),
                   kkt.pos_w[qp.bound_var], qp.bound_sign * data.gaps, 1e-9 * (1.0 + qp.bound_scale))


@dataclass
class _Walk:
    """The method's memory from one iteration to the next."""

    last: _Proposal | None = None
    single: bool = False  # after a cycle: one change per iteration
    fewest: float = np.inf  # fewest changes an iteration asked for
    stalled: int = 0  # iterations since
    offset: np.ndarray | None = None  # penalty-target corrections, carried from one solve to the next
    seen: set[bytes] = field(default_factory=set)
    blocked: np.ndarray | None = None  # rows whose activation made the matrix singular


@dataclass
class _Proposal:
    """The changes the solution of the set ``state`` asks for (each array: row indices)."""

    state: np.ndarray
    leave: np.ndarray  # active with z < 0, most negative first
    saturate: np.ndarray  # soft, active with z > rho
    relax: np.ndarray  # saturated with a negative slack
    enter: np.ndarray  # violated, most violated first
    determined: np.ndarray

    @property
    def changes(self) -> int:
        return self.leave.size + self.saturate.size + self.relax.size + self.enter.size


def _start_state(data: QPData, determined: np.ndarray) -> np.ndarray:
    """The working set as a row state; a row on both bounds of a variable is left out."""
    qp = data.qp
    start = data.working_set & ~determined
    both = np.bincount(qp.bound_var[start], minlength=qp.n_w) > 1
    return np.where(start & ~both[qp.bound_var], _ACTIVE, _INACTIVE).astype(np.int8)


def _solve_set(s: _Setup, walk: _Walk, state: np.ndarray):
    """Step 1: the KKT solve of the set ``state`` and its residual test; returns ``(x, residual at the fixed
    variables, the active rows)``. :class:`numpy.linalg.LinAlgError` when the set is singular."""
    data, kkt = s.data, s.kkt
    var, sign = data.qp.bound_var, data.qp.bound_sign
    on = np.flatnonzero(state == _ACTIVE)
    pos = s.row_pos[on]
    base, scale, q_fixed = s.base, s.q_scale, None
    saturated = state == _SATURATED
    if data.qp.bound_soft.any() and saturated.any():
        q_it = data.gradient.copy()
        np.add.at(q_it, var[saturated], sign[saturated] * data.soft_price)
        scale = 1.0 + np.abs(q_it).max(initial=0.0) + np.abs(data.rhs).max(initial=0.0)
        base, q_fixed = kkt.stacked(-q_it, data.rhs), data.gradient[var[on]]
    values = s.sign_gaps[on]
    x, _ = kkt.solve_at(s.matrix, base, pos, values, offset=walk.offset, penalty=s.penalty)
    residual = residual_test(kkt, s.matrix, x, base, pos, scale, q_fixed=q_fixed)
    if residual is None:  # a numerically singular factorization
        raise np.linalg.LinAlgError("KKT solve inaccurate")
    return x, residual, on


def _propose(s: _Setup, state: np.ndarray, x: np.ndarray, residual: np.ndarray, on: np.ndarray):
    """Step 2: the multipliers of the set's solution and the changes they ask for; returns
    ``(proposal, z, excess)``, or ``(None, None, excess)`` when a hard row :math:`x_0` determines is violated."""
    qp, rho = s.data.qp, s.data.soft_price
    sign, soft = qp.bound_sign, qp.bound_soft
    z = np.zeros(qp.n_bounds)
    z_active = -sign[on] * residual
    z[on] = z_active
    excess = sign * x[s.row_pos] - s.data.gaps  # > 0: the row is violated
    violated = excess > s.tol_primal
    active = state == _ACTIVE
    if soft.any():
        saturated = state == _SATURATED
        z[saturated] = rho
        tol_dual = 1e-9 * (1.0 + np.abs(z).max(initial=0.0))
        saturate = np.flatnonzero(active & soft & (z > rho + tol_dual))
        # a determined row is inactive, or saturated (soft); a violated hard one goes to the backend
        relax = np.flatnonzero((saturated & (excess < -s.tol_primal)) | (s.determined & saturated & ~violated))
        inactive = state == _INACTIVE
    else:
        tol_dual = 1e-9 * (1.0 + np.abs(z_active).max(initial=0.0))
        saturate = relax = _NO_INDEX
        inactive = ~active
    if violated[s.determined & ~soft].any():  # a hard bound x_0 already violates: the backend's case
        return None, None, excess
    leave = on[z_active < -tol_dual]
    enter = np.flatnonzero(violated & inactive)
    if enter.size > 1:
        enter = enter[np.argsort(-excess[enter] / (1.0 + qp.bound_scale[enter]))]  # most violated first
    leave = leave[np.argsort(z[leave])] if leave.size > 1 else leave
    return _Proposal(state, leave, saturate, relax, enter, s.determined), z, excess


def _settled(s: _Setup, state: np.ndarray, x: np.ndarray, z: np.ndarray, excess: np.ndarray, it: int) -> QPSolution:
    """Step 3: the solution of a set that asks for no change."""
    qp, kkt, rho = s.data.qp, s.kkt, s.data.soft_price
    soft = qp.bound_soft
    z = np.where(soft, np.clip(z, 0.0, rho), np.maximum(z, 0.0))
    slack = np.where(state == _SATURATED, np.maximum(excess, 0.0), 0.0)[soft] if soft.any() else np.zeros(0)
    active = state != _INACTIVE
    return QPSolution(QPStatus.SOLVED, "active set converged", x[kkt.pos_w], x[kkt.pos_lam].reshape(qp.N + 1, qp.nx),
                      z, slack, active=active, fixed=state == _ACTIVE, method="active-set", rows=int(active.sum()),
                      kkt_solves=it)


def _unsettled(rows: np.ndarray, it: int) -> QPSolution:
    return QPSolution(QPStatus.NOT_SETTLED, "active set not settled", active=rows, method="active-set",
                      rows=int(rows.sum()), kkt_solves=it)


def _after_singular(walk: _Walk, state: np.ndarray) -> np.ndarray | None:
    """The next set after a singular one: none active if the start set itself conflicts, else the last set plus
    the more violated half of the rows it asked to enter (a single conflicting row is blocked); None: give up."""
    if walk.last is None:
        return np.zeros_like(state) if np.any(state != _INACTIVE) else None
    entered = np.flatnonzero((state == _ACTIVE) & (walk.last.state != _ACTIVE))
    if entered.size <= 1:
        walk.blocked[entered] = True
    nxt = _next_state(walk.last, walk.single, walk.blocked, limit=max(1, entered.size // 2))
    return None if nxt is None or nxt.tobytes() in walk.seen else nxt


def _advance(walk: _Walk, proposal: _Proposal) -> np.ndarray | None:
    """The next set from ``proposal``, with the stall and cycle safeguards; None: give up."""
    walk.last = proposal
    walk.seen.add(proposal.state.tobytes())
    if proposal.changes < walk.fewest:
        walk.fewest, walk.stalled = proposal.changes, 0
    else:
        walk.stalled += 1
        if walk.stalled >= STALL_LIMIT:  # no new fewest changes for a while: the set is not settling
            return None
    nxt = _next_state(proposal, walk.single, walk.blocked)
    if nxt is not None and nxt.tobytes() in walk.seen:  # a cycle: one change per iteration from here
        walk.single = True
        nxt = _next_state(proposal, walk.single, walk.blocked)
    return None if nxt is None or nxt.tobytes() in walk.seen else nxt


def active_set_solve(data: QPData, max_iterations: int) -> QPSolution:
    """Primal-dual active-set iterations on the QP ``data`` from its working set (module docstring), at most
    ``max_iterations`` KKT solves. ``SOLVED`` or ``NOT_SETTLED``; never raises on a singular set."""
    s = _Setup.of(data)
    state = _start_state(data, s.determined)
    walk = _Walk(offset=np.zeros(s.kkt.n), blocked=np.zeros(data.qp.n_bounds, dtype=bool))
    for it in range(1, max_iterations + 1):
        try:
            x, residual, on = _solve_set(s, walk, state)
        except np.linalg.LinAlgError:
            nxt = _after_singular(walk, state)
            if nxt is None:
                return _unsettled((state if walk.last is None else walk.last.state) != _INACTIVE, it)
            state = nxt
            continue
        proposal, z, excess = _propose(s, state, x, residual, on)
        violated = excess > s.tol_primal
        if proposal is None:
            return _unsettled((state != _INACTIVE) | violated, it)
        if not proposal.changes:
            return _settled(s, state, x, z, excess, it)
        nxt = _advance(walk, proposal)
        if nxt is None:
            return _unsettled((state != _INACTIVE) | violated, it)
        state = nxt
    return _unsettled(state != _INACTIVE, max_iterations)


def _next_state(p: _Proposal, single: bool, blocked: np.ndarray, limit: int | None = None) -> np.ndarray | None:
    """All proposed changes (at most ``limit`` rows entering, the most violated first), or one, after a
    cycle: the most violated row enters, else the most negative multiplier leaves."""
    new = p.state.copy()
    enter = p.enter[~blocked[p.enter]][:limit]
    # every proposed change is a real one (the four lists are disjoint and each changes its rows' state)
    if not single:
        if not (p.leave.size or p.saturate.size or p.relax.size or enter.size):
            return None
        new[p.leave] = _INACTIVE
        if p.saturate.size:
            new[p.saturate] = _SATURATED
        if p.relax.size:
            new[p.relax] = np.where(p.determined[p.relax], _INACTIVE, _ACTIVE)
        if enter.size:
            new[enter] = np.where(p.determined[enter], _SATURATED, _ACTIVE)
    elif enter.size:
        new[enter[0]] = _SATURATED if p.determined[enter[0]] else _ACTIVE
    elif p.leave.size:
        new[p.leave[0]] = _INACTIVE
    elif p.saturate.size:
        new[p.saturate[0]] = _SATURATED
    elif p.relax.size:
        new[p.relax[0]] = _INACTIVE if p.determined[p.relax[0]] else _ACTIVE
    else:
        return None
    return new
