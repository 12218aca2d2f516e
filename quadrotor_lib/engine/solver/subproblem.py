r"""One SQP subproblem: the QP of a linearization, with the Hessian safeguards of a Lagrangian Hessian.

A Lagrangian Hessian (exact or finite differences) may have indefinite stage blocks while the QP is
convex where it matters. The candidates, in order, until one gives an accepted step:

1. the plain QP. With positive semidefinite blocks it goes to the QP solver with the curvature test
   :math:`d^\top H d \ge \kappa \|d\|^2`. With indefinite blocks, the solver's local method (the
   active set) is accepted when the reduced Hessian is positive definite on the null space of the
   dynamics *and of the active rows* (:class:`~quadrotor_lib.engine.solver.convexify.ActiveSetInertia`);
   otherwise :math:`H + \delta I` with the smallest :math:`\delta` of IPOPT's sequence that passes that
   test is solved from the same set (the *inertia correction on the active set*, which keeps the
   convergence superlinear at an optimum indefinite only along active bounds). A QP the local method
   does not settle goes to the global method (the backend) when the reduced Hessian on the dynamics
   null space alone is positive definite;
2. with a global method alone, the *fixed-set convexification* (:class:`~.convexify.FixedSet`):
   the working-set rows the iterate sits at held at their bound by a penalty, accepted when their
   corrected multipliers are non-negative (a KKT point of the plain QP);
3. the convexified QP (:mod:`~quadrotor_lib.engine.solver.convexify`: same step, positive semidefinite
   blocks), after the same inertia correction on the dynamics alone where needed;
4. a convex fallback: when the multipliers are the last QP's own (the last step was full; at the first
   iteration, the guess) and not all zero, the Gauss-Newton Hessian plus the positive part of the dynamics'
   curvature (``"positive-curvature"``, :func:`~quadrotor_lib.engine.solver.hessian.with_positive_curvature`),
   otherwise the Gauss-Newton Hessian :math:`\nabla^2 J` alone (a blend of multipliers after a short step is
   no curvature estimate to keep).
   When the correction exceeds its cap, the Lagrangian Hessian is skipped (Gauss-Newton) for the next 1, 2,
   4, ... iterations, at most ``MAX_SKIP`` (so that superlinear convergence resumes within that many
   iterations of the Lagrangian passing again).

**Damping**: after a step shorter than 1/5 a Levenberg-Marquardt term :math:`\mu I` is added to the
Lagrangian Hessian, from ``damping_init`` and growing by ``inertia_delta_growth`` while steps stay
short (up to :math:`10^4` ``damping_init``); each full step divides it by 3 (dropped below
:math:`10^{-6}` ``damping_init``). An infeasible QP ends the candidates at once (its feasible set does
not depend on :math:`H`).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from ..ocp import OptimalControlProblem
from .convexify import (
    ActiveSetInertia,
    Convexified,
    FixedSet,
    convexify,
    has_negative_eigenvalue,
    inertia_correction,
    shifted,
)
from .hessian import FALLBACKS, with_positive_curvature
from .interface import QPData, QPSolution, QPSolver
from .kkt_system import determined_rows
from .linearization import Linearization
from .options import SQPOptions
from .qp import OCPQP
from .status import QPStatus

__all__ = ["MAX_SKIP", "HessianMemory", "Step", "SubproblemContext", "solve_subproblem"]

_SHORT_STEP = 0.2  # a step length below this (three halvings or more) raises the damping
_DAMPING_FLOOR = 1e-6  # damping below this share of damping_init is dropped
_DAMPING_CAP = 1e4  # the damping stays below this multiple of damping_init
_AT_BOUND = 1e-8  # a row of the working set whose gap is below this times 1 + its scale is held
MAX_SKIP = 16  # longest run of iterations that skip a failed Lagrangian Hessian before it is tried again


@dataclass
class HessianMemory:
    """What one iteration's Hessian safeguards tell the next (IPOPT keeps the last :math:`\\delta` too)."""

    delta: float = 0.0  # last inertia correction (the next one starts from a third of it)
    skip: int = 0  # iterations left that go straight to Gauss-Newton
    backoff: int = 1  # length of the next skip, doubled at each failure of the correction (up to MAX_SKIP)
    damping: float = 0.0  # Levenberg-Marquardt term on a Lagrangian Hessian
    full_step: bool = True  # the last step was full (the multipliers are its QP's), or there was none yet

    def stepped(self, alpha: float, opts: SQPOptions, lagrangian: bool) -> None:
        """Record whether the step of length ``alpha`` was full (:attr:`full_step`) and adapt :attr:`damping`
        to it after a ``lagrangian`` step (module docstring)."""
        self.full_step = alpha == 1.0
        if opts.damping_init == 0.0 or not lagrangian:
            return
        if alpha < _SHORT_STEP:
            self.damping = min(_DAMPING_CAP * opts.damping_init,
                               max(opts.damping_init, opts.inertia_delta_growth * self.damping))
        elif alpha == 1.0 and self.damping > 0.0:
            self.damping = self.damping / 3.0 if self.damping > _DAMPING_FLOOR * opts.damping_init else 0.0

    @property
    def lagrangian_skipped(self) -> bool:
        """True while a failed Lagrangian Hessian is skipped (this iteration goes straight to Gauss-Newton)."""
        return self.skip > 0

    def gave_up(self) -> None:
        """The Lagrangian Hessian failed (correction above its cap): skip it for a while."""
        self.skip, self.backoff = self.backoff, min(2 * self.backoff, MAX_SKIP)


@dataclass(frozen=True)
class SubproblemContext:
    """What stays the same over the subproblems of one SQP solve."""

    problem: OptimalControlProblem
    qp: OCPQP
    opts: SQPOptions
    kind: str  # the Hessian asked for: "exact", "finite-difference" or "gauss-newton"
    solver: QPSolver
    memory: HessianMemory


@dataclass
class Step:
    """The subproblem's outcome: the QP solution (its ``lam`` in the original QP's terms) and its Hessian."""

    solution: QPSolution
    hessian: str = "gauss-newton"
    delta: float = 0.0
    convexified: bool = False
    assembly_time: float = 0.0

    @property
    def ok(self) -> bool:
        return self.solution.solved

    @property
    def lagrangian(self) -> bool:
        """Whether the step's Hessian is the Lagrangian one (not a fallback)."""
        return self.hessian not in FALLBACKS


@dataclass
class _Candidate:
    hessian: str
    values: np.ndarray  # the QP Hessian's values in OCPQP's structure
    q_shift: np.ndarray | None = None  # gradient correction of a convexified QP (over w)
    convex: Convexified | None = None
    delta: float = 0.0
    blocks: np.ndarray | None = None  # stage blocks of an indefinite plain candidate (for the inertia tests)
    terminal: np.ndarray | None = None
    inertia: ActiveSetInertia | None = None
    fixed: FixedSet | None = None  # rows held by a penalty (the fixed-set convexification)

    def inertia_test(self, A: np.ndarray, B: np.ndarray) -> ActiveSetInertia:
        """The :class:`ActiveSetInertia` of :attr:`blocks` without fixed variables, built at the first call."""
        if self.inertia is None:
            self.inertia = ActiveSetInertia(self.blocks, self.terminal, A, B)
        return self.inertia


def _fixed_set(lin: Linearization, ctx: SubproblemContext, plain: _Candidate, b_dyn: np.ndarray,
               working_set: np.ndarray) -> _Candidate | None:
    """The fixed-set convexification (module docstring) of ``plain`` on the hard rows of ``working_set`` the
    iterate is at (gap below ``_AT_BOUND`` of their scale; not a row :math:`x_0` determines); None when there is
    none, a variable is held twice or the reduced Hessian stays indefinite."""
    qp = ctx.qp
    at_bound = lin.gaps <= _AT_BOUND * (1.0 + qp.bound_scale)
    rows = np.flatnonzero(working_set & at_bound & ~qp.bound_soft & ~determined_rows(qp, lin.C))
    fixed = FixedSet.of(rows, qp.bound_var[rows], qp.bound_sign[rows], lin.gaps[rows], plain.blocks, plain.terminal)
    convex = None
    if rows.size and np.unique(fixed.var).size == rows.size:
        convex = fixed.convexify(plain.blocks, plain.terminal, lin.A, lin.B, b_dyn)
    if convex is None:
        return None
    q_shift = qp.stage_vector(convex.gradient_shift)
    q_shift[fixed.var] += fixed.linear_term()
    return _Candidate(plain.hessian, qp.hessian_values(ctx.problem, convex.blocks, terminal=convex.terminal),
                      q_shift, convex, fixed=fixed)


def _candidates(lin: Linearization, ctx: SubproblemContext, b_dyn: np.ndarray,
                working_set: np.ndarray) -> Iterator[_Candidate]:
    """The Hessians to try, in order: plain Lagrangian, (with a global method alone) fixed-set convexified,
    convexified (with inertia correction), the convex fallback."""
    problem, qp, memory, kind = ctx.problem, ctx.qp, ctx.memory, ctx.kind
    lagrangian = None
    if kind != "gauss-newton" and memory.lagrangian_skipped:
        memory.skip -= 1
    elif kind != "gauss-newton":
        lagrangian = lin.blocks(problem, kind)
        blocks, terminal = shifted(lagrangian, problem.cost.terminal_block(), memory.damping)
        indefinite = has_negative_eigenvalue(blocks)
        plain = _Candidate(kind, qp.hessian_values(problem, blocks, terminal),
                           blocks=blocks if indefinite else None, terminal=terminal)
        yield plain
        if indefinite and ctx.solver.local_solver() is None:
            fixed = _fixed_set(lin, ctx, plain, b_dyn, working_set)
            if fixed is not None:
                yield fixed
        if indefinite:
            test = plain.inertia_test(lin.A, lin.B)

            def trial(dl: float) -> Convexified | None:
                # the pivot test first (one factorization); the convexifying sweep only where it passes
                return convexify(*shifted(blocks, terminal, dl), lin.A, lin.B, b_dyn) if test.positive(dl) else None

            convex, delta = trial(0.0), 0.0
            if convex is None:  # inertia correction: H + delta I, delta growing geometrically
                delta, convex = inertia_correction(trial, ctx.opts, memory)
            else:
                memory.delta = 0.0
            if convex is None:
                memory.gave_up()
            else:
                yield _Candidate(kind, qp.hessian_values(problem, convex.blocks, terminal=convex.terminal),
                                 qp.stage_vector(convex.gradient_shift), convex, delta)
    cost = lin.blocks(problem, "gauss-newton")
    if lagrangian is None or not memory.full_step or not lin.lam[1:].any():
        yield _Candidate("gauss-newton", qp.hessian_values(problem, cost))
    else:
        yield _Candidate("positive-curvature", qp.hessian_values(problem, with_positive_curvature(cost, lagrangian)))


def _set_inertia(cand: _Candidate, lin: Linearization, qp: OCPQP, guess: QPSolution) -> ActiveSetInertia:
    """The inertia test of an indefinite candidate on the fixed rows of the local solution ``guess``
    (the rows of its last iterate when it did not settle)."""
    fixed = guess.fixed if guess.fixed is not None else guess.active & ~qp.bound_soft
    return cand.inertia_test(lin.A, lin.B).on(qp.bound_var[fixed])


def _local(cand: _Candidate, data: QPData, lin: Linearization, ctx: SubproblemContext, local: QPSolver):
    """The local method on an indefinite candidate, with the inertia correction on its active set.
    Returns ``(solution, candidate, accepted)``."""
    guess = local.solve(replace(data, curvature_threshold=None))
    if guess.active is None:  # failed without an iterate (e.g. an injected fault): no set to correct on
        return guess, cand, False
    test = _set_inertia(cand, lin, ctx.qp, guess)
    if guess.solved and test.positive():
        return guess, cand, True
    reason = ("active set converged (rejected: reduced Hessian indefinite on its active set)" if guess.solved
              else "active set not settled on the indefinite QP")
    delta, passed = inertia_correction(test.positive, ctx.opts, ctx.memory)
    if passed:
        blocks, terminal = shifted(cand.blocks, cand.terminal, delta)
        corrected = _Candidate(cand.hessian, ctx.qp.hessian_values(ctx.problem, blocks, terminal), delta=delta,
                               blocks=blocks, terminal=terminal, inertia=cand.inertia.shifted(delta))
        second = local.solve(replace(data, hessian=corrected.values, working_set=guess.active,
                                     curvature_threshold=None)).after(guess)
        if second.solved and _set_inertia(corrected, lin, ctx.qp, second).positive():
            return second, corrected, True
        cand, guess = corrected, second
    if guess.solved:
        guess.status = QPStatus.REJECTED
    guess.reason = reason
    return guess, cand, False


def _solve_candidate(cand: _Candidate, data: QPData, lin: Linearization, ctx: SubproblemContext):
    """One candidate through the QP solver; returns ``(solution or None, candidate)`` (None: not tried)."""
    if cand.blocks is None:
        return ctx.solver.solve(data), cand
    local, tried = ctx.solver.local_solver(), None
    if local is not None:
        tried, cand, accepted = _local(cand, data, lin, ctx, local)
        if accepted:
            ctx.solver.accepted(tried)
            return tried, cand
        if tried.status is QPStatus.REJECTED:
            return tried, cand
    if not cand.inertia_test(lin.A, lin.B).positive():
        # an interior-point method needs a QP convex on its feasible set: this one is not
        return tried, cand
    solution = ctx.solver.global_solver().solve(replace(data, hessian=cand.values))
    return (solution if tried is None else solution.after(tried)), cand


def solve_subproblem(lin: Linearization, ctx: SubproblemContext, defects: np.ndarray, *,
                     working_set: np.ndarray, time_limit: float | None) -> Step:
    """The step of the SQP subproblem at ``lin`` asking for the removal of ``defects`` (the linearization's,
    or a share of them), from ``working_set``; the Hessian safeguards of the module docstring."""
    t0 = time.perf_counter()
    ctx.solver.begin()
    b = -defects.ravel()
    tally = QPSolution(QPStatus.FAILED, "not solved")
    for cand in _candidates(lin, ctx, -defects[1:], working_set):
        q = lin.gradient if cand.q_shift is None else lin.gradient + cand.q_shift
        plain = cand.hessian not in FALLBACKS and cand.convex is None
        data = QPData(ctx.qp, cand.values, lin.C, q, b, lin.gaps, lin.rho, working_set,
                      curvature_threshold=ctx.opts.curvature_threshold if plain else None,
                      kkt_residual=lin.kkt.residual, time_limit=time_limit)
        solution, cand = _solve_candidate(cand, data, lin, ctx)
        if solution is None:
            continue
        held = cand.fixed.multipliers(solution.z, solution.step) if solution.solved and cand.fixed else None
        if held is not None:
            solution.z[cand.fixed.rows], solution.active[cand.fixed.rows] = held, True
        elif solution.solved and cand.fixed:
            solution.status, solution.reason = QPStatus.REJECTED, f"{solution.reason} (rejected: a held row leaves)"
        tally = solution.after(tally)
        if solution.solved:
            if cand.convex is not None:
                solution.lam = cand.convex.multipliers(solution.lam, solution.step[ctx.qp.x_idx])
            return Step(solution, cand.hessian, cand.delta, cand.convex is not None,
                        time.perf_counter() - t0 - solution.time)
        if solution.status is QPStatus.INFEASIBLE:
            break
    return Step(tally, assembly_time=time.perf_counter() - t0 - tally.time)
