r"""The steps of the active-set method of :mod:`~quadrotor_lib.engine.solver.qp.active_set`, compiled with numba.

A bound row is ``INACTIVE``, ``ACTIVE`` (its variable fixed at the bound) or ``SATURATED`` (a soft row
priced at :math:`\rho`, its slack free). One iteration is :func:`solve_set` (the KKT solve of the set on
the Riccati recursion of :mod:`~quadrotor_lib.engine.solver.qp.riccati`, with the penalty targets of
:mod:`~quadrotor_lib.engine.solver.qp.kkt_system`, and its residual test), :func:`propose` (the multipliers and the
changes they ask for) and :func:`advance` (the next set, with the cycle and stall safeguards);
:func:`iterate` runs them from a start set. The QP travels as four named tuples: the ``matrix``
(:class:`~quadrotor_lib.engine.solver.qp.kkt_system.KKTMatrix`), :class:`Vectors`, :class:`BoundRows` and
:class:`Settings`; a step's proposal is a :class:`Changes`, the search's memory a :class:`Walk`.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from .riccati import add_diagonal, factor, matvec, penalty_solve

__all__ = ["ACTIVE", "INACTIVE", "SATURATED", "SETTLED", "BoundRows", "Changes", "Penalty", "Settings", "Vectors",
           "Walk", "fixed_solve", "iterate"]


#: The right-hand side in KKT order, :math:`q`, :math:`b`, the KKT positions of :math:`w` and of :math:`\lambda`.
Vectors = namedtuple("Vectors", "base gradient rhs pos_w pos_lam")
#: Per bound row: KKT position and index of its variable, sign, soft flag, gap, primal tolerance, scale, and
#: whether :math:`x_0` determines it.
BoundRows = namedtuple("BoundRows", "pos var sign soft gaps tol_primal bound_scale determined")
#: The fixing penalty, the gradient's scale, the soft rows' price, refinements and the iteration limits.
Settings = namedtuple("Settings", "penalty q_scale rho refinements max_iterations stall_limit")
#: The fixing penalty and the number of refinements of :func:`fixed_solve`.
Penalty = namedtuple("Penalty", "penalty refinements")
#: The rows a set's solution asks to leave, saturate, relax and enter.
Changes = namedtuple("Changes", "leave saturate relax enter")
#: The sets solved so far (rows of ``seen``), ``counts`` ``[seen sets, single, fewest changes, stalled
#: iterations]`` (updated in place), and the rows whose activation made the matrix singular.
Walk = namedtuple("Walk", "seen counts blocked")

INACTIVE, ACTIVE, SATURATED = 0, 1, 2
SETTLED, NOT_SETTLED = 0, 1


@njit(cache=True)
def _largest_abs(v):
    return np.abs(v).max() if v.size else 0.0


@njit(cache=True)
def fixed_solve(matrix, b, pos, values, offset, limits):
    """The KKT solve of ``matrix`` for the right-hand side ``b`` (KKT order) with the KKT positions ``pos`` held
    at ``values`` by the penalty of :mod:`~quadrotor_lib.engine.solver.qp.kkt_system` (``limits``: a
    :class:`Penalty`); ``offset`` carries the penalty-target corrections from one solve to the next (updated in
    place). Returns ``(ok, x)``: not ``ok`` when the matrix is singular or the values are inconsistent with
    the dynamics (a degenerate set)."""
    blocks, terminal, A, B = matrix.blocks, matrix.terminal, matrix.A, matrix.B
    penalty, refinements = limits.penalty, limits.refinements
    if pos.size:
        blocks, terminal = add_diagonal(blocks, terminal, pos, np.full(pos.size, penalty), A.shape[1], B.shape[2])
    parts, negative = factor(blocks, terminal, A, B)
    if negative < 0:  # a vanishing pivot: the set is singular
        return False, b
    tol = 1e-10 * (1.0 + _largest_abs(values))
    converged, x, t = penalty_solve(parts, (A, B), b, (pos, values, values + offset[pos]),
                                    (penalty, tol, refinements))
    if not converged:  # the fixed values are inconsistent with the dynamics
        return False, x
    offset[pos] = t - values
    x[pos] = values
    return True, x


@njit(cache=True)
def solve_set(matrix, vectors, rows, scalars, state, offset):
    """Step 1: the KKT solve of the set ``state`` and its residual test (dynamics rows and stationarity of the
    free variables to 1e-9 of the data's scale). Returns ``(ok, x, residual at the fixed variables, the
    active rows)``; not ``ok`` when the set is singular or the solve inaccurate."""
    base, gradient, rhs, pos_w, pos_lam = vectors.base, vectors.gradient, vectors.rhs, vectors.pos_w, vectors.pos_lam
    pos_all, var, sign, soft, gaps = rows.pos, rows.var, rows.sign, rows.soft, rows.gaps
    scale, rho = scalars.q_scale, scalars.rho
    on = np.flatnonzero(state == ACTIVE)
    pos = pos_all[on]
    b, q_fixed = base, np.empty(0)
    saturated = state == SATURATED
    priced = soft.any() and saturated.any()  # the right-hand side holds the saturated rows' prices
    if priced:
        q_it = gradient.copy()
        for r in range(state.size):
            if saturated[r]:
                q_it[var[r]] += sign[r] * rho
        scale = 1.0 + _largest_abs(q_it) + _largest_abs(rhs)
        b = base.copy()
        b[pos_w] = -q_it
        q_fixed = gradient[var[on]]
    values = sign[on] * gaps[on]
    ok, x = fixed_solve(matrix, b, pos, values, offset, Penalty(scalars.penalty, scalars.refinements))
    if not ok or not np.isfinite(x).all():
        return False, x, values, on
    Mx = matvec(matrix.blocks, matrix.terminal, matrix.A, matrix.B, x)
    residual = Mx - b  # H d + C^T lambda + q at the variables, C d - b at the dynamics rows
    at_fixed = Mx[pos] + q_fixed if priced else residual[pos]
    residual[pos] = 0.0
    tol = 1e-9 * scale
    accurate = (_largest_abs(residual[pos_lam]) <= tol
                and _largest_abs(residual[pos_w]) <= tol * (1.0 + _largest_abs(x[pos_lam])))
    return accurate, x, at_fixed, on


@njit(cache=True)
def propose(rows, rho, state, x, residual, on):
    """Step 2: the multipliers of the set's solution and the changes they ask for. Returns ``(ok, changes, z,
    excess)``: rows leaving (most negative multiplier first), saturating, relaxed and entering (most violated
    first); not ``ok`` when a hard row :math:`x_0` determines is violated."""
    pos, sign, soft, gaps = rows.pos, rows.sign, rows.soft, rows.gaps
    tol_primal, bound_scale, determined = rows.tol_primal, rows.bound_scale, rows.determined
    z = np.zeros(state.size)
    z_active = -sign[on] * residual
    z[on] = z_active
    excess = sign * x[pos] - gaps  # > 0: the row is violated
    violated = excess > tol_primal
    active = state == ACTIVE
    none = np.zeros(0, dtype=np.int64)
    saturate, relax = none, none
    if soft.any():
        saturated = state == SATURATED
        z[saturated] = rho
        tol_dual = 1e-9 * (1.0 + _largest_abs(z))
        saturate = np.flatnonzero(active & soft & (z > rho + tol_dual))
        # a determined row is inactive, or saturated (soft); a violated hard one goes to the backend
        relax = np.flatnonzero((saturated & (excess < -tol_primal)) | (determined & saturated & ~violated))
        inactive = state == INACTIVE
    else:
        tol_dual = 1e-9 * (1.0 + _largest_abs(z_active))
        inactive = ~active
    if (violated & determined & ~soft).any():  # a hard bound x_0 already violates: the backend's case
        return False, Changes(none, none, none, none), z, excess
    leave = on[z_active < -tol_dual]
    enter = np.flatnonzero(violated & inactive)
    if enter.size > 1:  # stable sorts: ties in row order, the same on every machine
        enter = enter[np.argsort(-excess[enter] / (1.0 + bound_scale[enter]), kind="mergesort")]
    if leave.size > 1:
        leave = leave[np.argsort(z[leave], kind="mergesort")]
    return True, Changes(leave, saturate, relax, enter), z, excess


@njit(cache=True)
def next_state(state, changes, determined, blocked, single, limit):
    """All the ``changes`` asked of ``state`` (at most ``limit`` rows
    entering, the most violated first; ``limit`` < 0: no limit), or one after a cycle (``single``): the most
    violated row enters, else the most negative multiplier leaves. Returns ``(found, next set)``."""
    leave, saturate, relax, enter = changes.leave, changes.saturate, changes.relax, changes.enter
    new = state.copy()
    enter = enter[~blocked[enter]]
    if limit >= 0:
        enter = enter[:limit]
    if not single:
        if not (leave.size or saturate.size or relax.size or enter.size):
            return False, new
        for r in leave:
            new[r] = INACTIVE
        for r in saturate:
            new[r] = SATURATED
        for r in relax:
            new[r] = INACTIVE if determined[r] else ACTIVE
        for r in enter:
            new[r] = SATURATED if determined[r] else ACTIVE
    elif enter.size:
        new[enter[0]] = SATURATED if determined[enter[0]] else ACTIVE
    elif leave.size:
        new[leave[0]] = INACTIVE
    elif saturate.size:
        new[saturate[0]] = SATURATED
    elif relax.size:
        new[relax[0]] = INACTIVE if determined[relax[0]] else ACTIVE
    else:
        return False, new
    return True, new


@njit(cache=True)
def _seen(seen, count, state):
    for i in range(count):
        if (seen[i] == state).all():
            return True
    return False


@njit(cache=True)
def _remember(seen, count, state):
    """``seen`` with ``state`` as its row ``count`` (doubled in size when full)."""
    if count == seen.shape[0]:
        grown = np.empty((2 * count, seen.shape[1]), dtype=seen.dtype)
        grown[:count] = seen
        seen = grown
    seen[count] = state
    return seen


@njit(cache=True)
def advance(walk, state, changes, determined, stall_limit):
    """The next set after ``state`` asked for ``changes`` (step 2), with the stall and cycle safeguards of the
    :class:`Walk` ``walk``. Returns ``(found, next set, walk)``."""
    counts, blocked = walk.counts, walk.blocked
    seen = _remember(walk.seen, counts[0], state)
    counts[0] += 1
    walk = Walk(seen, counts, blocked)
    n_changes = changes.leave.size + changes.saturate.size + changes.relax.size + changes.enter.size
    if n_changes < counts[2]:
        counts[2], counts[3] = n_changes, 0
    else:
        counts[3] += 1
        if counts[3] >= stall_limit:  # no new fewest changes for a while: the set is not settling
            return False, state, walk
    found, new = next_state(state, changes, determined, blocked, counts[1] == 1, -1)
    if found and _seen(seen, counts[0], new):  # a cycle: one change per iteration from here
        counts[1] = 1
        found, new = next_state(state, changes, determined, blocked, True, -1)
    return found and not _seen(seen, counts[0], new), new, walk


@njit(cache=True)
def after_singular(walk, last, state, determined):
    """The next set after the singular set ``state``: none active if no set was solved yet (``last`` is
    ``(has_last, last state, its changes)``), else the last set plus the more violated half of the rows it
    asked to enter (a single conflicting row is blocked). Returns ``(found, next set)``."""
    seen, counts, blocked = walk.seen, walk.counts, walk.blocked
    has_last, last_state, changes = last
    if not has_last:
        return (state != INACTIVE).any(), np.zeros_like(state)
    entered = np.flatnonzero((state == ACTIVE) & (last_state != ACTIVE))
    if entered.size <= 1:
        blocked[entered] = True
    found, new = next_state(last_state, changes, determined, blocked, counts[1] == 1, max(1, entered.size // 2))
    return found and not _seen(seen, counts[0], new), new


@njit(cache=True)
def iterate(matrix, vectors, rows, scalars, start):
    """The active-set iterations from the set ``start``, at most ``max_iterations`` KKT solves. Returns
    ``(code, solves, state, x, z, excess, rows held)``: ``SETTLED`` (``x``, ``z``, ``excess`` those of the
    solution of ``state``) or ``NOT_SETTLED``, ``rows held`` then the rows to hand on: those of the last solved
    set and the violated ones, or after a singular set those of the last solved set, or at the iteration
    limit those of the next set."""
    max_iterations, stall_limit = scalars.max_iterations, scalars.stall_limit
    determined, tol_primal = rows.determined, rows.tol_primal
    m = start.size
    walk = Walk(np.empty((min(max_iterations, 16), m), dtype=np.int8), np.array([0, 0, m + 1, 0]),
                np.zeros(m, dtype=np.bool_))
    none = np.zeros(0, dtype=np.int64)
    last = (False, start, Changes(none, none, none, none))
    offset = np.zeros(vectors.base.size)
    state, x, z, excess = start, vectors.base, np.zeros(m), np.zeros(m)
    for it in range(1, max_iterations + 1):
        ok, x, residual, on = solve_set(matrix, vectors, rows, scalars, state, offset)
        if not ok:
            found, nxt = after_singular(walk, last, state, determined)
            if not found:
                return NOT_SETTLED, it, state, x, z, excess, (last[1] if last[0] else state) != INACTIVE
            state = nxt
            continue
        ok, changes, z, excess = propose(rows, scalars.rho, state, x, residual, on)
        held = (state != INACTIVE) | (excess > tol_primal)
        if not ok:
            return NOT_SETTLED, it, state, x, z, excess, held
        if not (changes.leave.size or changes.saturate.size or changes.relax.size or changes.enter.size):
            return SETTLED, it, state, x, z, excess, held
        last = (True, state, changes)
        found, nxt, walk = advance(walk, state, changes, determined, stall_limit)
        if not found:
            return NOT_SETTLED, it, state, x, z, excess, held
        state = nxt
    return NOT_SETTLED, max_iterations, state, x, z, excess, state != INACTIVE
