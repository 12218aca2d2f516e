r"""One SQP subproblem: the active-set path, bound screening, the Hessian safeguards and the backend calls.

**Active-set path** (``SQPOptions.active_set_iterations`` > 0, the default): each candidate QP
is first given to :func:`~quadrotor_lib.solver.active_set.active_set_solve`, started from the
working set (the previous QP's active rows, or the MPC's shifted set). A settled active set is
the exact solution of the QP with every bound row, and no backend is called. Otherwise the QP
goes to the backend with every bound row (the active set is not known, so screening would likely
leave out rows the step crosses and cost a second solve), and so do the later candidates of the
same subproblem; and since an unsettled set tends to recur, the next 1, 2, 4, ... subproblems of
the solve go straight to the backend, with every row too (reset by the next settled set), so that
a problem on which the method does not work costs little more than the backend alone. A set that
does not settle on an *indefinite* QP (a Lagrangian Hessian) does not count: the method has no
guarantee there, and the convex candidates that follow (convexified, Gauss-Newton) still try the
active-set path (on the cart-pole swing-up this replaced two Clarabel solves by four KKT solves).

**Bound screening** (backend QPs). Only the bound rows in the working set, or whose gap is below
``bound_screening`` times their scale, enter the QP. A solution of this relaxed QP that
keeps every left-out row satisfied solves the QP with all rows (a minimizer of a
relaxation that is feasible for the full problem is optimal for it). When the step
crosses left-out rows, the crossed rows are returned (``crossed``, for the caller's
working set) and the QP is solved again with every row, so that the iterates stay within the bounds. A
caller that carries the working set over from its previous solve (the MPC does, shifted by
one stage) makes that second solve rare.

An earlier policy kept a real-time step that crossed left-out rows (one QP per step, the
controller clipping what it applies). It tracked as well under the course pushes, but under
pushes 2.5 times larger the RTI controller diverged (seed 0: 107 QP failures, the quadrotor
hundreds of metres below the start), where the re-solve keeps it flying; so it was dropped.
Cutting the step at the first crossed row instead kept one QP but raised the tracking error
to 0.88 m and stalled the Gauss-Newton cart-pole swing-up.

**Hessian safeguards** for a Lagrangian Hessian (exact or finite differences), whose
stage blocks may be indefinite while the QP is convex where it matters:

1. the plain QP: on the active-set path its solution is accepted when it is a strict local
   minimizer of the QP, i.e. when the reduced Hessian is positive definite on the null space of the
   dynamics *and of the active bound rows* (:class:`~quadrotor_lib.solver.convexify.ActiveSetInertia`,
   one banded Cholesky factorization); the backend gets it only when its reduced Hessian on the
   dynamics null space is positive definite (the QP is then convex on its feasible set, which is what
   an interior-point method needs; the same test without fixed variables), with the curvature test
   :math:`d^\top H d \ge \kappa \|d\|^2` on its step;
2. otherwise (a saddle point, or a set that does not settle) the *inertia correction on that active
   set*: :math:`H + \delta I` with the smallest :math:`\delta` of IPOPT's sequence
   (``inertia_delta_init`` or a third of the last one, times ``inertia_delta_growth``, up to
   ``inertia_delta_max``) that passes the same test, solved on the active-set path and tested again;
3. then the same inertia test on the dynamics alone (the band of step 1 without the fixed variables,
   one banded Cholesky factorization per :math:`\delta`): where it passes, the Riccati sweep of
   :mod:`~quadrotor_lib.solver.convexify` rewrites the QP in its convexified form (same step), tried
   on the active-set path, then by the backend; if it fails, the same correction without the active set.
   The banded test is the stricter of the two (its finite penalty refuses a reduced curvature below
   :math:`10^{-9}` to :math:`10^{-7}` of :math:`\max_j |H_{jj}|` in one-stage examples, the more the
   stronger its coupling to the penalized directions, where the sweep accepts :math:`10^{-10}`), so
   a nearly singular reduced Hessian gets :math:`\delta \ge` ``inertia_delta_init`` instead of none; the
   sweep costs 0.5 to 1 ms in Python on the cart-pole (:math:`N = 80`) against about 0.03 ms for the
   factorization. A corrected candidate's tests keep the penalty scale of the uncorrected one;
4. then the Gauss-Newton Hessian :math:`H = \nabla^2 J` (convex by construction). After a
   fall-back the Lagrangian Hessian is skipped for 1, 2, 4, ... iterations, so a problem
   on which it keeps failing costs no more than Gauss-Newton.

Step 2 is what keeps the convergence superlinear at an optimum whose Hessian is indefinite only
along active bounds (the cart-pole swing-up: the force saturates): the equality-only test of step 3
corrects such an iterate at every iteration, with :math:`\delta \approx 10^{-2}`, and the last
digits then come at a linear rate (on that problem about 25 iterations from a stationarity of
:math:`10^{-2}` to :math:`10^{-6}`, against 3 with the active set in the test).

**Damping** (``SQPOptions.damping_init``). Far from a solution the Lagrangian step can be long and
poor (a swing-up: the pole turned by 10 rad in one step), and the line search then cuts it at every
iteration. After a step shorter than 1/5 (three halvings or more) a Levenberg-Marquardt term
:math:`\mu I` is added to the Lagrangian Hessian, :math:`\mu` starting at ``damping_init`` and
growing by ``inertia_delta_growth`` while steps stay short, up to :math:`10^4` ``damping_init``;
each full step divides it by 3, and it is dropped below :math:`10^{-6}` ``damping_init``. Only
steps of the Lagrangian Hessian adapt it (a Gauss-Newton fall-back step does not), and a damped
step never counts for the ``tol_step`` convergence test. Near the solution steps are full and the damping
vanishes geometrically, so the local rate is kept. Measured on the benchmark's three systems and
eight others (acrobot, pendulum and cart-pole variants): cart-pole swing-up 100 iterations without
it, 57 with it; the same at N = 100, 131 and 88; an acrobot swing-up 274 and 284; the other eight
within two iterations.

An infeasible QP ends the candidate loop at once (its feasible set does not depend on :math:`H`);
:func:`~quadrotor_lib.solver.solve_sqp` then relaxes the linearized constraints.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import qpsolvers

from ..ocp import OptimalControlProblem
from .active_set import active_set_solve, banded_kkt
from .backend import solve_qp
from .convexify import ActiveSetInertia, Convexified, convexify
from .options import SQPOptions
from .qp import OCPQP, pad_columns

__all__ = ["HessianMemory", "Subproblem", "solve_subproblem"]


@dataclass
class Subproblem:
    """What one subproblem returns: the step (None on failure) and its statistics."""

    d: np.ndarray | None
    lam: np.ndarray | None
    z: np.ndarray | None  # multipliers of all bound rows (zero for rows left out)
    slack: np.ndarray | None
    status: str
    solves: int
    rows: int
    hessian: str
    delta: float
    convexified: bool
    backend_time: float  # QP-solve time: active-set iterations and backend calls
    assembly_time: float
    crossed: np.ndarray  # rows left out of the QP that the step crosses
    warnings: list[str] = field(default_factory=list)
    kkt_solves: int = 0  # banded KKT solves of the active-set method
    active_set: bool = False  # solved by the active-set method (no backend call)
    active_rows: np.ndarray | None = None  # rows at their bound in the solution (the next QP's start)

    @classmethod
    def failed(cls, status: str, n_bounds: int, solves: int = 0, rows: int = 0, backend_time: float = 0.0,
               assembly_time: float = 0.0, warnings: list[str] | None = None, kkt_solves: int = 0) -> Subproblem:
        """A subproblem that was not solved (no step), with its statistics."""
        return cls(None, None, None, None, status, solves, rows, "gauss-newton", 0.0, False, backend_time,
                   assembly_time, np.zeros(n_bounds, dtype=bool), warnings or [], kkt_solves)

    @property
    def infeasible(self) -> bool:
        """True when the backend reported the QP infeasible."""
        return _primal_infeasible(self.status)


def _primal_infeasible(status: str) -> bool:
    """True for a backend status saying the QP has no feasible point (not "dual infeasible")."""
    text = status.lower().replace("_", " ").replace("primalinfeasible", "primal infeasible")
    return "primal infeasible" in text


@dataclass
class HessianMemory:
    """What one iteration's Hessian safeguards tell the next (IPOPT keeps the last :math:`\\delta` too)."""

    delta: float = 0.0  # last inertia correction (the next one starts from a third of it, as in IPOPT)
    skip: int = 0  # iterations left that go straight to Gauss-Newton
    backoff: int = 1  # length of the next skip, doubled at each failure of the correction
    active_set_skip: int = 0  # subproblems left that go straight to the backend
    active_set_backoff: int = 1  # length of the next such skip, doubled at each unsettled active set
    damping: float = 0.0  # Levenberg-Marquardt term on a Lagrangian Hessian, adapted to the step lengths

    def stepped(self, alpha: float, opts: SQPOptions, lagrangian: bool) -> None:
        """Adapt :attr:`damping` to the step length ``alpha`` the line search took (module docstring);
        ``lagrangian`` says whether the step came from the (damped) Lagrangian Hessian: a Gauss-Newton
        step leaves the damping as it is."""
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

    def active_set_turn(self) -> bool:
        """True when this subproblem may try the active-set path (counts down a skip otherwise)."""
        if self.active_set_skip > 0:
            self.active_set_skip -= 1
            return False
        return True

    def active_set_failed(self) -> None:
        """The active set did not settle: send the next 1, 2, 4, ... subproblems straight to the backend."""
        self.active_set_skip, self.active_set_backoff = self.active_set_backoff, 2 * self.active_set_backoff

    def gave_up(self) -> None:
        """The Lagrangian Hessian failed (correction above its cap): skip it for a while."""
        self.skip, self.backoff = self.backoff, 2 * self.backoff


_SHORT_STEP = 0.2  # a step length below this (three halvings or more) raises the damping
_DAMPING_FLOOR = 1e-6  # damping below this share of damping_init is dropped
_DAMPING_CAP = 1e4  # the damping stays below this multiple of damping_init


@dataclass
class _Candidate:
    hessian: str
    qp: OCPQP
    values: np.ndarray  # the QP Hessian's values in OCPQP's structure (what the active-set path reads)
    q_shift: np.ndarray | None = None  # gradient correction of a convexified QP
    convex: Convexified | None = None
    delta: float = 0.0
    blocks: np.ndarray | None = None  # stage blocks of an indefinite plain candidate (for the inertia tests)
    terminal: np.ndarray | None = None
    inertia: ActiveSetInertia | None = None  # inertia test of blocks on the dynamics null space (inertia_test)
    _P: object = field(default=None, init=False, repr=False, compare=False)

    @property
    def P(self):
        """The sparse QP Hessian (the backend's, and the curvature test's), built at the first use."""
        if self._P is None:
            self._P = self.qp.hessian_csc(self.values)
        return self._P

    def inertia_test(self, A: np.ndarray, B: np.ndarray) -> ActiveSetInertia:
        """The :class:`ActiveSetInertia` of :attr:`blocks` without fixed variables, built at the first call."""
        if self.inertia is None:
            self.inertia = ActiveSetInertia(self.blocks, self.terminal, A, B)
        return self.inertia


def _candidates(qp: OCPQP, problem: OptimalControlProblem, opts: SQPOptions, blocks_fn, kind: str,
                A: np.ndarray, B: np.ndarray, b_dyn: np.ndarray, memory: HessianMemory):
    """Yield the Hessians to try, in order: plain Lagrangian, convexified (with inertia correction), Gauss-Newton."""
    if kind != "gauss-newton" and memory.lagrangian_skipped:
        memory.skip -= 1
    elif kind != "gauss-newton":
        blocks, terminal = _shifted(blocks_fn(kind), 2.0 * problem.Q_terminal, memory.damping)
        indefinite = _indefinite(blocks)
        plain = _Candidate(kind, qp, qp.hessian_values(problem, blocks, terminal),
                           blocks=blocks if indefinite else None, terminal=terminal)
        yield plain
        if indefinite:
            test = plain.inertia_test(A, B)

            def trial(dl: float) -> Convexified | None:
                # the banded Cholesky test first (one factorization); the Riccati sweep only where it passes
                # (the test is slightly stricter than the sweep: see the module docstring)
                return convexify(*_shifted(blocks, terminal, dl), A, B, b_dyn) if test.positive(dl) else None

            convex, delta = trial(0.0), 0.0
            if convex is None:  # inertia correction: H + delta I, delta growing geometrically
                delta, convex = _correction(trial, opts, memory)
            else:
                memory.delta = 0.0
            if convex is None:
                memory.gave_up()
            else:
                yield _Candidate(kind, qp, qp.hessian_values(problem, convex.blocks, terminal=convex.terminal),
                                 convex.gradient_shift, convex, delta)
    yield _Candidate("gauss-newton", qp, qp.hessian_values(problem, blocks_fn("gauss-newton")))


def _indefinite(blocks: np.ndarray) -> bool:
    r"""True when a stage block has a negative eigenvalue: ``eigvalsh``'s verdict, with two cheap verdicts
    first that cannot contradict it.

    A diagonal entry below :math:`-10^{-8}` of the largest one (the smallest eigenvalue is at most the
    smallest diagonal entry, and eigvalsh's rounding is far smaller) says yes; a Cholesky factor of every
    :math:`H_k - \tau_k I`, :math:`\tau_k = 10^{-10} n \max |H_k|` (every eigenvalue above a margin that
    eigvalsh's rounding cannot cross), says no. A nearly singular block, which eigvalsh may see a rounding
    error below zero, or a non-finite one falls through to eigvalsh.
    """
    if np.isfinite(blocks).all():
        diagonal = np.diagonal(blocks, axis1=1, axis2=2)
        if diagonal.min() < -1e-8 * np.abs(diagonal).max():
            return True
        n = blocks.shape[1]
        margin = 1e-10 * n * np.abs(blocks).max(axis=(1, 2))
        try:
            np.linalg.cholesky(blocks - margin[:, None, None] * np.eye(n))
            return False
        except np.linalg.LinAlgError:
            pass  # nearly singular, or indefinite off the diagonal
    return bool(np.linalg.eigvalsh(blocks)[:, 0].min() < 0.0)


def _shifted(blocks: np.ndarray, terminal: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Stage and terminal blocks plus :math:`\\delta I` (the same arrays when :math:`\\delta = 0`)."""
    if delta == 0.0:
        return blocks, terminal
    return blocks + delta * np.eye(blocks.shape[1]), terminal + delta * np.eye(terminal.shape[0])


def _correction(trial: Callable[[float], object], opts: SQPOptions, memory: HessianMemory):
    """IPOPT's inertia-correction sequence: :math:`\\delta` from ``inertia_delta_init`` (or a third of the
    last one) times ``inertia_delta_growth`` up to ``inertia_delta_max``, until ``trial(delta)`` is
    truthy. Returns ``(delta, trial(delta))``, or ``(0, None)`` past the cap; ``memory.delta`` keeps it."""
    delta = max(opts.inertia_delta_init, memory.delta / 3.0)
    while delta <= opts.inertia_delta_max:
        outcome = trial(delta)
        if outcome:
            memory.delta = delta
            return delta, outcome
        delta *= opts.inertia_delta_growth
    memory.delta = 0.0
    return 0.0, None


def _active_set_inertia(cand: _Candidate, qp: OCPQP, A: np.ndarray, B: np.ndarray, guess) -> ActiveSetInertia:
    """The inertia test of an indefinite plain candidate on the fixed rows of the active-set iterate ``guess``
    (its last iterate when it did not settle)."""
    fixed = guess.fixed if guess.fixed is not None else guess.rows & ~qp.bound_soft
    return cand.inertia_test(A, B).on(qp.bound_var[fixed])


def _corrected(qp, problem, opts, cand, test: ActiveSetInertia, C, q, b, gaps, rho, guess, memory):
    """Inertia correction on the active set of ``guess`` (``test``, its inertia test): the smallest
    :math:`\\delta` of IPOPT's sequence for which the test passes, then the QP with :math:`H + \\delta I` from
    that set. Returns ``(solution, candidate)``, both None when the correction exceeds ``inertia_delta_max``."""
    delta, passed = _correction(test.positive, opts, memory)
    if not passed:
        return None, None
    blocks, terminal = _shifted(cand.blocks, cand.terminal, delta)
    corrected = _Candidate(cand.hessian, qp, qp.hessian_values(problem, blocks, terminal), delta=delta, blocks=blocks,
                           terminal=terminal, inertia=cand.inertia.shifted(delta))  # built for test
    second = active_set_solve(qp, banded_kkt(qp), corrected.values, C, q, b, gaps, rho, guess.rows,
                              opts.active_set_iterations)
    return second, corrected


def solve_subproblem(
    qp: OCPQP,
    problem: OptimalControlProblem,
    opts: SQPOptions,
    blocks_fn: Callable[[str], np.ndarray],
    kind: str,
    grad: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    C,
    defects: np.ndarray,
    gaps: np.ndarray,
    working_set: np.ndarray,
    qp_kwargs: dict,
    memory: HessianMemory,
) -> Subproblem:
    """Solve the SQP subproblem with bound screening and the Hessian safeguards (module docstring).

    ``blocks_fn(kind)`` returns the stage blocks of the Hessian of that kind; ``A``, ``B``
    are the dynamics Jacobians and ``C`` the values of the equality Jacobian in OCPQP's structure
    (:meth:`~quadrotor_lib.solver.qp.OCPQP.constraint_values`; the CSC matrix is built only for a
    backend QP); ``working_set`` (bool, one per bound row) is where the active-set path starts and
    forces rows into a backend QP; ``qp_kwargs`` go to the backend; ``memory`` is read and updated.
    ``backend_time`` of the result is the whole QP-solve time (active-set iterations and backend
    calls); ``slack`` has one entry per soft row of the QP that was solved (all soft rows on the active-set path).
    """
    t0 = time.perf_counter()
    backend_time = 0.0
    rho = problem.state_bound_penalty or 0.0
    b = -defects.ravel()
    # the active-set path: tried once per subproblem, unless unsettled sets sent the last ones to the backend,
    # which then gets every row (the active set is not known, and screening would likely cost a second solve)
    try_active = bool(opts.active_set_iterations) and memory.active_set_turn()
    if opts.bound_screening is None or (opts.active_set_iterations and not try_active):
        in_qp = np.ones(qp.n_bounds, dtype=bool)
    else:
        in_qp = working_set | (gaps <= opts.bound_screening * qp.bound_scale)
    b_tol = 1e-6 * (1.0 + np.abs(b).max(initial=0.0))
    solves, kkt_solves, status, messages = 0, 0, "not solved", []
    crossed_rows = np.zeros(qp.n_bounds, dtype=bool)
    resolved = False
    candidates = _candidates(qp, problem, opts, blocks_fn, kind, A, B, -defects[1:], memory)
    cand = next(candidates)
    rows = G = C_sparse = None
    while cand is not None:
        q = grad if cand.q_shift is None else grad + qp.stage_vector(cand.q_shift)
        plain = cand.hessian != "gauss-newton" and cand.convex is None
        if try_active and not resolved:
            t_b = time.perf_counter()
            guess = active_set_solve(qp, banded_kkt(qp), cand.values, C, q, b, gaps, rho, working_set,
                                     opts.active_set_iterations)
            kkt_solves += guess.iterations
            accepted = guess.converged
            test = None if cand.blocks is None else _active_set_inertia(cand, qp, A, B, guess)
            if test is not None and not (accepted and test.positive()):
                # a saddle point of the indefinite QP, or a set that does not settle: correct the
                # Hessian on the (last) active set
                status = ("active set converged (rejected: reduced Hessian indefinite on its active set)" if accepted
                          else "active set not settled on the indefinite QP")
                second, corrected = _corrected(qp, problem, opts, cand, test, C, q, b, gaps, rho, guess, memory)
                accepted = False
                if second is not None:
                    kkt_solves += second.iterations
                    cand, guess = corrected, second
                    accepted = second.converged and _active_set_inertia(corrected, qp, A, B, second).positive()
            elif accepted and plain and cand.blocks is None:
                curvature = float(guess.d @ (cand.P @ guess.d))
                if curvature < opts.curvature_threshold * float(guess.d @ guess.d):
                    status, accepted = f"active set converged (rejected: curvature {curvature:.1e})", False
            backend_time += time.perf_counter() - t_b
            if accepted:
                memory.active_set_backoff = 1
                d = guess.d
                lam = guess.lam if cand.convex is None else cand.convex.multipliers(guess.lam, d[qp.x_idx])
                elapsed = time.perf_counter() - t0
                return Subproblem(d, lam, guess.z, guess.slack, "active set converged", solves, guess.active,
                                  cand.hessian, cand.delta, cand.convex is not None, backend_time,
                                  elapsed - backend_time, crossed_rows, messages, kkt_solves, True, guess.rows)
            if guess.converged:  # rejected by a test on the Hessian: try the next one
                cand = next(candidates, None)
                continue
            if cand.blocks is None:
                memory.active_set_failed()
                try_active = False  # the later candidates of this subproblem go to the backend too
            # (on an indefinite QP the method has no guarantee: that it did not settle says nothing of the
            # convex candidates that follow, which still try the active-set path)
            # the active set is not known: the backend QP gets every row (screening would likely leave
            # out rows the step crosses, and cost a second solve)
            in_qp = np.ones(qp.n_bounds, dtype=bool)
            rows = None
        if cand.blocks is not None and not cand.inertia_test(A, B).positive():
            # an interior-point backend needs a QP convex on its feasible set: this one is not (the
            # reduced Hessian on the dynamics null space is indefinite), its convexified form may be
            cand = next(candidates, None)
            continue
        if C_sparse is None:  # the backend's (the active-set path reads the values)
            C_sparse = qp.constraint_csc(C)
        if rows is None:
            rows = np.flatnonzero(in_qp)
            G, h, q_s = qp.inequalities(rows, gaps, rho)
            n_s = q_s.size
            C_pad = pad_columns(C_sparse, n_s)
        t_b = time.perf_counter()
        outcome = solve_qp(opts.qp_solver, qpsolvers.Problem(
            pad_columns(cand.P, n_s, square=True), np.concatenate([q, q_s]), G, h, C_pad, b), qp_kwargs)
        backend_time += time.perf_counter() - t_b
        solves += 1
        status = outcome.status
        messages += outcome.warnings
        sol = outcome.solution
        if sol is None:
            if _primal_infeasible(status):
                break
            cand = next(candidates, None)
            continue
        d = sol.x[: qp.n_w]
        eq_res = np.abs(C_sparse @ d - b).max(initial=0.0)
        curvature = float(d @ (cand.P @ d))
        # the curvature test guards a plain Lagrangian Hessian only: a convexified one passed
        # the inertia test, Gauss-Newton is convex already
        if eq_res > b_tol or (plain and curvature < opts.curvature_threshold * float(d @ d)):
            status = f"{status} (rejected: equality residual {eq_res:.1e}, curvature {curvature:.1e})"
            cand = next(candidates, None)
            continue
        # rows left out of the QP that the step crosses join the working set
        out = np.flatnonzero(~in_qp)
        if out.size:
            move = qp.bound_sign[out] * d[qp.bound_var[out]]  # decrease of the gap per unit step
            crossed = out[move > gaps[out] + 1e-9 * (1.0 + qp.bound_scale[out])]
            crossed_rows[crossed] = True
            if crossed.size and not resolved:
                # solve again with every row, so that the step stays within the bounds (a
                # real-time step that crossed them diverged under large pushes)
                in_qp = np.ones(qp.n_bounds, dtype=bool)
                rows = np.flatnonzero(in_qp)
                G, h, q_s = qp.inequalities(rows, gaps, rho)
                n_s = q_s.size
                C_pad = pad_columns(C_sparse, n_s)
                resolved = True
                continue
        z = np.zeros(qp.n_bounds)
        z_sol = np.asarray(sol.z, dtype=float) if sol.z is not None else np.zeros(0)
        if z_sol.size:
            z[rows] = np.maximum(z_sol[: rows.size], 0.0)
        lam = np.asarray(sol.y, dtype=float).reshape(qp.N + 1, qp.nx)
        if cand.convex is not None:
            lam = cand.convex.multipliers(lam, d[qp.x_idx])
        elapsed = time.perf_counter() - t0
        return Subproblem(d, lam, z, sol.x[qp.n_w :], status, solves, rows.size, cand.hessian, cand.delta,
                          cand.convex is not None, backend_time, elapsed - backend_time, crossed_rows, messages,
                          kkt_solves, False, z > 1e-6 * max(1.0, float(z.max(initial=0.0))))
    elapsed = time.perf_counter() - t0
    return Subproblem.failed(status, qp.n_bounds, solves, 0 if rows is None else rows.size, backend_time,
                             elapsed - backend_time, messages, kkt_solves)
