r"""The Hessian safeguards of the SQP: :class:`HessianPolicy`, one object per solve that owns its memory.

A Lagrangian Hessian (exact or finite differences) may have indefinite stage blocks while the QP is
convex where it matters. The candidates, in order, until one gives an accepted step:

1. the plain QP. With positive semidefinite blocks it goes to the QP solver with the curvature test
   :math:`d^\top H d \ge \kappa \|d\|^2`. With indefinite blocks the QP is handed over as ``indefinite``
   to a solver that :attr:`~quadrotor_lib.engine.solver.qp.QPSolver.finds_kkt_points` (the active set):
   its KKT point is accepted when the reduced Hessian is positive definite on the null space of the
   dynamics *and of the active rows* (:class:`~quadrotor_lib.engine.solver.qp.ActiveSetInertia`);
   otherwise :math:`H + \delta I` with the smallest :math:`\delta` of IPOPT's sequence that passes that
   test is solved from the same set (the *inertia correction on the active set*, which keeps the
   convergence superlinear at an optimum indefinite only along active bounds). A QP whose KKT point
   is not found goes to the methods that need a convex QP (``local_tried``) when the reduced Hessian on
   the dynamics null space alone is positive definite;
2. with a solver that does not find KKT points, the fixed-set convexification
   (:mod:`~quadrotor_lib.engine.solver.sqp.fixed_set`);
3. the convexified QP (:mod:`~quadrotor_lib.engine.solver.qp.convexification`: same step, positive semidefinite
   blocks), after the same inertia correction on the dynamics alone where needed;
4. a convex fallback: when the multipliers are the last QP's own (the last step was full; at the first
   iteration, the guess) and not all zero, the Gauss-Newton Hessian plus the positive part of the dynamics'
   curvature (``"positive-curvature"``, :func:`~quadrotor_lib.engine.solver.sqp.hessian.with_positive_curvature`),
   otherwise the Gauss-Newton Hessian :math:`\nabla^2 J` alone (a blend of multipliers after a short step is
   no curvature estimate to keep).
   When the correction exceeds its cap, the Lagrangian Hessian is skipped (Gauss-Newton) for the next 1, 2,
   4, ... iterations, at most ``MAX_SKIP``.

**Damping**: after a step shorter than 1/5 a Levenberg-Marquardt term :math:`\mu I` is added to the
Lagrangian Hessian, from ``damping_init`` and growing by ``inertia_delta_growth`` while steps stay
short (up to :math:`10^4` ``damping_init``); each full step divides it by 3 (dropped below
:math:`10^{-6}` ``damping_init``). An infeasible QP ends the candidates at once (its feasible set does
not depend on :math:`H`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ...ocp import OptimalControlProblem
from ..qp import (
    OCPQP,
    ActiveSetInertia,
    Convexified,
    QPData,
    QPSolution,
    QPSolver,
    QPStatus,
    convexify,
    has_negative_eigenvalue,
    shifted,
)
from .fixed_set import FixedSet
from .hessian import FALLBACKS, with_positive_curvature
from .linearization import Linearization
from .options import SQPOptions

__all__ = ["MAX_SKIP", "HessianPolicy", "Step"]

_SHORT_STEP = 0.2  # a step length below this (three halvings or more) raises the damping
_DAMPING_FLOOR = 1e-6  # damping below this share of damping_init is dropped
_DAMPING_CAP = 1e4  # the damping stays below this multiple of damping_init
MAX_SKIP = 16  # longest run of iterations that skip a failed Lagrangian Hessian before it is tried again


@dataclass(frozen=True)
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

    def on_rows_of(self, qp: OCPQP, guess: QPSolution, A: np.ndarray, B: np.ndarray) -> ActiveSetInertia:
        """The inertia test on the rows the KKT point ``guess`` holds (its last iterate's when not settled)."""
        fixed = guess.fixed if guess.fixed is not None else guess.active & ~qp.bound_soft
        return self.inertia_test(A, B).on(qp.bound_var[fixed])


@dataclass
class HessianPolicy:
    """The Hessian safeguards of one SQP solve (module docstring) and what one iteration tells the next.

    ``kind`` is the Hessian asked for (``"exact"``, ``"finite-difference"`` or ``"gauss-newton"``);
    the memory: the last inertia correction ``delta`` (the next one starts from a third of it, as in
    IPOPT), the iterations left that ``skip`` the Lagrangian Hessian and the ``backoff`` (length of the
    next skip), the Levenberg-Marquardt ``damping``, and whether the last step was full (``full_step``).
    """

    problem: OptimalControlProblem
    qp: OCPQP
    opts: SQPOptions
    kind: str
    solver: QPSolver
    delta: float = 0.0
    skip: int = 0
    backoff: int = 1
    damping: float = 0.0
    full_step: bool = True

    @property
    def lagrangian_skipped(self) -> bool:
        """True while a failed Lagrangian Hessian is skipped (the iteration goes straight to Gauss-Newton)."""
        return self.skip > 0

    def stepped(self, alpha: float, lagrangian: bool) -> None:
        """Record whether the step of length ``alpha`` was full; adapt the damping after a ``lagrangian`` step."""
        opts = self.opts
        self.full_step = alpha == 1.0
        if opts.damping_init == 0.0 or not lagrangian:
            return
        if alpha < _SHORT_STEP:
            self.damping = min(_DAMPING_CAP * opts.damping_init,
                               max(opts.damping_init, opts.inertia_delta_growth * self.damping))
        elif alpha == 1.0 and self.damping > 0.0:
            self.damping = self.damping / 3.0 if self.damping > _DAMPING_FLOOR * opts.damping_init else 0.0

    def gave_up(self) -> None:
        """The correction passed its cap: skip the Lagrangian Hessian ``backoff`` iterations, then twice as long."""
        self.skip, self.backoff = self.backoff, min(2 * self.backoff, MAX_SKIP)

    def inertia_correction(self, trial: Callable[[float], Any]) -> tuple[float, Any]:
        """IPOPT's inertia correction: :math:`\\delta` from ``inertia_delta_init`` (or a third of the last one)
        times ``inertia_delta_growth`` up to ``inertia_delta_max``, until ``trial(delta)`` is truthy; returns
        ``(delta, trial(delta))`` and keeps ``delta``, or ``(0, None)`` past the cap."""
        opts = self.opts
        delta = max(opts.inertia_delta_init, self.delta / 3.0)
        while delta <= opts.inertia_delta_max:
            outcome = trial(delta)
            if outcome:
                self.delta = delta
                return delta, outcome
            delta *= opts.inertia_delta_growth
        self.delta = 0.0
        return 0.0, None

    def step(self, lin: Linearization, defects: np.ndarray, *, working_set: np.ndarray,
             time_limit: float | None) -> Step:
        """The step of the subproblem at ``lin`` asking for the removal of ``defects`` (the linearization's,
        or a share of them), from ``working_set``: the candidates of the module docstring in turn."""
        t0 = time.perf_counter()
        b, b_dyn = -defects.ravel(), -defects[1:]
        tally = QPSolution(QPStatus.FAILED, "not solved")
        plain, lagrangian = self._plain(lin)
        candidates = (lambda: plain, lambda: self._fixed_set(lin, plain, b_dyn, working_set),
                      lambda: self._convexified(lin, plain, b_dyn), lambda: self._fallback(lin, lagrangian))
        for make in candidates:
            cand = make()
            if cand is None:
                continue
            q = lin.gradient if cand.q_shift is None else lin.gradient + cand.q_shift
            data = QPData(self.qp, cand.values, lin.C, q, b, lin.gaps, lin.rho, working_set,
                          curvature_threshold=self.opts.curvature_threshold if cand is plain else None,
                          kkt_residual=lin.kkt.residual, time_limit=time_limit)
            solution, cand = self._solve(cand, data, lin)
            if solution is None:
                continue
            if cand.fixed is not None and solution.solved:
                solution = cand.fixed.held(solution)
            tally = solution.after(tally)
            if tally.solved:
                if cand.convex is not None:
                    tally = replace(tally, lam=cand.convex.multipliers(tally.lam, tally.step[self.qp.x_idx]))
                return Step(tally, cand.hessian, cand.delta, cand.convex is not None,
                            time.perf_counter() - t0 - tally.effort.time)
            if tally.status is QPStatus.INFEASIBLE:
                break
        return Step(tally, assembly_time=time.perf_counter() - t0 - tally.effort.time)

    # ------------------------------------------------------------------ the candidates
    def _plain(self, lin: Linearization) -> tuple[_Candidate | None, np.ndarray | None]:
        """The plain Lagrangian candidate and the Lagrangian blocks; ``(None, None)`` for Gauss-Newton or while
        the Lagrangian Hessian is skipped (one iteration of the skip used up)."""
        if self.kind == "gauss-newton":
            return None, None
        if self.lagrangian_skipped:
            self.skip -= 1
            return None, None
        lagrangian = lin.blocks(self.problem, self.kind)
        blocks, terminal = shifted(lagrangian, self.problem.cost.terminal_block(), self.damping)
        indefinite = has_negative_eigenvalue(blocks)
        return _Candidate(self.kind, self.qp.hessian_values(self.problem, blocks, terminal),
                          blocks=blocks if indefinite else None, terminal=terminal), lagrangian

    def _fixed_set(self, lin: Linearization, plain: _Candidate | None, b_dyn: np.ndarray,
                   working_set: np.ndarray) -> _Candidate | None:
        """The fixed-set convexification of an indefinite ``plain`` candidate, for a solver that does not find
        KKT points; None otherwise, or when no row is held or the reduced Hessian stays indefinite."""
        if plain is None or plain.blocks is None or self.solver.finds_kkt_points:
            return None
        fixed = FixedSet.at_bound(self.qp, lin.gaps, lin.C, working_set, plain.blocks, plain.terminal)
        found = None if fixed is None else fixed.convexify(self.qp, plain.blocks, plain.terminal, lin.A, lin.B, b_dyn)
        if found is None:
            return None
        convex, q_shift = found
        return _Candidate(plain.hessian, self.qp.hessian_values(self.problem, convex.blocks, terminal=convex.terminal),
                          q_shift, convex, fixed=fixed)

    def _convexified(self, lin: Linearization, plain: _Candidate | None, b_dyn: np.ndarray) -> _Candidate | None:
        """The convexified candidate of an indefinite ``plain`` one, with the inertia correction on the
        dynamics where needed; None otherwise (and past the correction's cap, which starts a skip)."""
        if plain is None or plain.blocks is None:
            return None
        blocks, terminal, test = plain.blocks, plain.terminal, plain.inertia_test(lin.A, lin.B)

        def trial(dl: float) -> Convexified | None:
            # the pivot test first (one factorization); the convexifying sweep only where it passes
            return convexify(*shifted(blocks, terminal, dl), lin.A, lin.B, b_dyn) if test.positive(dl) else None

        convex, delta = trial(0.0), 0.0
        if convex is None:  # inertia correction: H + delta I, delta growing geometrically
            delta, convex = self.inertia_correction(trial)
        else:
            self.delta = 0.0
        if convex is None:
            self.gave_up()
            return None
        return _Candidate(self.kind, self.qp.hessian_values(self.problem, convex.blocks, terminal=convex.terminal),
                          self.qp.stage_vector(convex.gradient_shift), convex, delta)

    def _fallback(self, lin: Linearization, lagrangian: np.ndarray | None) -> _Candidate:
        """Gauss-Newton, or Gauss-Newton plus the positive curvature of the dynamics (module docstring)."""
        cost = lin.blocks(self.problem, "gauss-newton")
        if lagrangian is None or not self.full_step or not lin.lam[1:].any():
            return _Candidate("gauss-newton", self.qp.hessian_values(self.problem, cost))
        return _Candidate("positive-curvature",
                          self.qp.hessian_values(self.problem, with_positive_curvature(cost, lagrangian)))

    # ------------------------------------------------------------------ solving one candidate
    def _solve(self, cand: _Candidate, data: QPData, lin: Linearization) -> tuple[QPSolution | None, _Candidate]:
        """One candidate through the QP solver; ``(solution or None, candidate)`` (None: not tried)."""
        if cand.blocks is None:
            return self.solver.solve(data), cand
        tried = None
        if self.solver.finds_kkt_points:
            tried, cand, accepted = self._kkt_point(cand, data, lin)
            if accepted or tried.status is QPStatus.REJECTED:
                return tried, cand
        if not cand.inertia_test(lin.A, lin.B).positive():
            return tried, cand  # a method that needs a convex QP cannot take this one
        solution = self.solver.solve(replace(data, hessian=cand.values, local_tried=tried is not None))
        return (solution if tried is None else solution.after(tried)), cand

    def _kkt_point(self, cand: _Candidate, data: QPData, lin: Linearization) -> tuple[QPSolution, _Candidate, bool]:
        """A KKT point of an indefinite candidate, with the inertia correction on its active set.
        Returns ``(solution, candidate, accepted)``."""
        kkt_data = replace(data, curvature_threshold=None, indefinite=True)
        guess = self.solver.solve(kkt_data)
        if guess.active is None:  # failed without an iterate (e.g. an injected fault): no set to correct on
            return guess, cand, False
        test = cand.on_rows_of(self.qp, guess, lin.A, lin.B)
        if guess.solved and test.positive():
            return guess, cand, True
        reason = ("active set converged (rejected: reduced Hessian indefinite on its active set)" if guess.solved
                  else "active set not settled on the indefinite QP")
        delta, passed = self.inertia_correction(test.positive)
        if passed:
            blocks, terminal = shifted(cand.blocks, cand.terminal, delta)
            corrected = _Candidate(cand.hessian, self.qp.hessian_values(self.problem, blocks, terminal), delta=delta,
                                   blocks=blocks, terminal=terminal, inertia=cand.inertia.shifted(delta))
            second = self.solver.solve(replace(kkt_data, hessian=corrected.values, working_set=guess.active))
            second = second.after(guess)
            if second.solved and corrected.on_rows_of(self.qp, second, lin.A, lin.B).positive():
                return second, corrected, True
            cand, guess = corrected, second
        return guess.rejected(reason), cand, False
