r"""The SQP driver :func:`solve_sqp`.

Each iteration linearizes the problem at :math:`(w, \lambda)`, solves the QP of
:mod:`quadrotor_lib.solver.qp` (:mod:`~quadrotor_lib.solver.subproblem`: the active-set path,
started from the previous QP's active rows, then the backend with bound screening; Hessian
safeguards) and takes a step :math:`w \leftarrow w + \alpha d`,
:math:`(\lambda, z) \leftarrow (\lambda, z) + \alpha\,(\lambda_{QP} - \lambda, z_{QP} - z)`.

**Globalization** (:mod:`~quadrotor_lib.solver.globalization`): backtracking from
:math:`\alpha = 1` with IPOPT's filter (``globalization="filter"``, the default), falling back to the
exact L1 merit function :math:`\phi_\mu(w) = J(w) + \mu\,(\|c(w)\|_1 + \|\text{bound violation}\|_1)`
for an iteration in which the filter accepts no step (``globalization="merit"``: the merit function
alone). When the linearized constraints are inconsistent (an infeasible QP), the QP asks for only a
share of the defects, :math:`C d = \tau b` with :math:`\tau = 1/2, 1/4, \dots` (Powell, 1978): at an
iterate within the bounds :math:`d = 0` is feasible for :math:`\tau = 0`.

**Termination** (:class:`~quadrotor_lib.solver.SQPStatus`): the scaled KKT test of
:mod:`~quadrotor_lib.solver.kkt`, or a full step of inf-norm :math:`\le` ``tol_step`` at
a primal-feasible point; the acceptable test; the iteration and time budgets; failures.

**Timing** (as acados reports it): per iteration, *preparation* (``assembly_time``:
dynamics, Jacobians, Hessian, KKT measures, QP data) and *feedback* (``qp_time``: the QP
solves, active-set iterations and backend calls); :attr:`SQPResult.preparation_time` and :attr:`SQPResult.feedback_time`
sum them.
"""

from __future__ import annotations

import time

import numpy as np

from ..ocp import OptimalControlProblem
from .backend import BACKEND_DEFAULT_OPTIONS, clarabel_tolerances
from .errors import InvalidInputError
from .globalization import Filter, backtrack
from .hessian import jacobians_with_differences, lagrangian_blocks, resolve_hessian
from .inputs import check_callbacks, initial_guess
from .kkt import kkt_measures
from .options import SQPOptions
from .qp import OCPQP
from .results import SQPIteration, SQPResult
from .status import SQPStatus
from .subproblem import HessianMemory, solve_subproblem

__all__ = ["solve_sqp"]

_MIN_RELAXATION = 2.0**-10  # smallest share of the defects an inconsistent QP is relaxed to
_BOUND_TOL = 1e-9  # a hard-bound violation below this (times 1 + the bound's scale) counts as none


def _qp_kwargs(opts: SQPOptions, kkt: float, time_left: float | None) -> dict:
    kwargs = dict(opts.qp_options)
    for key, value in BACKEND_DEFAULT_OPTIONS.get(opts.qp_solver, {}).items():
        kwargs.setdefault(key, value)
    if opts.qp_solver == "clarabel":
        if opts.adaptive_qp_tolerance:
            for key, value in clarabel_tolerances(kkt).items():
                kwargs.setdefault(key, value)
        if time_left is not None:
            kwargs["time_limit"] = min(float(kwargs.get("time_limit", np.inf)), max(time_left, 1e-6))
    return kwargs


def solve_sqp(
    problem: OptimalControlProblem,
    x_guess: np.ndarray | None = None,
    u_guess: np.ndarray | None = None,
    options: SQPOptions | None = None,
    *,
    costate_guess: np.ndarray | None = None,
    qp: OCPQP | None = None,
    working_set: np.ndarray | None = None,
) -> SQPResult:
    """Solve an :class:`~quadrotor_lib.ocp.OptimalControlProblem` by sequential quadratic programming.

    Parameters
    ----------
    problem : OptimalControlProblem
        The problem; it is not modified.
    x_guess : ndarray, shape (N+1, nx), optional
        Initial states. Default: roll out ``u_guess`` from ``x0`` (a dynamically
        consistent guess), or ``x_ref`` if that rollout is not finite.
    u_guess : ndarray, shape (N, nu), optional
        Initial controls. Default: ``u_ref`` clipped to the bounds.
    options : SQPOptions, optional
        Solver settings.
    costate_guess : ndarray, shape (N+1, nx), optional
        Initial multipliers of the dynamics (warm start of a Lagrangian Hessian).
    qp : OCPQP, optional
        A prebuilt QP structure for this problem's sizes and bounds (reused by MPC).
    working_set : ndarray of bool, shape (qp.n_bounds,), optional
        Bound rows the first QP starts from (the active-set path) and holds (bound screening
        of a backend QP), e.g. the previous solve's :attr:`SQPResult.working_set`, shifted by
        :meth:`OCPQP.shift_working_set` in an MPC. Later QPs start from the rows active in
        the QP before them.

    Returns
    -------
    SQPResult
        Never raises on a solver failure: the status says what happened. Raises
        :class:`~quadrotor_lib.solver.InvalidInputError` on bad guesses or callback
        shapes; errors inside the user's callbacks propagate unchanged.
    """
    t_start = time.perf_counter()
    opts = options or SQPOptions()
    if not isinstance(problem, OptimalControlProblem):
        raise TypeError(f"problem must be an OptimalControlProblem, got {type(problem).__name__}")
    if not isinstance(opts, SQPOptions):
        raise TypeError(f"options must be an SQPOptions, got {type(opts).__name__}")
    kind = resolve_hessian(opts.hessian, problem)
    N, nx, nu = problem.horizon, problem.nx, problem.nu
    qp = qp or OCPQP(problem)
    if (qp.N, qp.nx, qp.nu) != (N, nx, nu):
        raise ValueError(f"qp structure is for (N, nx, nu)={(qp.N, qp.nx, qp.nu)}, problem has {(N, nx, nu)}")
    if working_set is None:
        carried = np.zeros(qp.n_bounds, dtype=bool)
    else:
        carried = np.array(working_set, dtype=bool)
        if carried.shape != (qp.n_bounds,):
            raise InvalidInputError(f"working_set must have shape ({qp.n_bounds},), got {carried.shape}")
    X, U, lam = initial_guess(problem, x_guess, u_guess, costate_guess)
    z = np.zeros(qp.n_bounds)
    rho_soft = problem.state_bound_penalty or 0.0

    def evaluate(w_: np.ndarray):
        X_, U_ = qp.unpack(w_)
        defects_ = problem.dynamics_defects(X_, U_)
        return X_, U_, defects_, problem.objective(X_, U_), qp.hard_violation(w_)

    def violation(defects_: np.ndarray, viol_: np.ndarray) -> float:
        """theta(w): L1 norm of the dynamics defects and of the hard-bound violation."""
        return float(np.abs(defects_).sum() + viol_.sum())

    def merit(obj_: float, defects_: np.ndarray, viol_: np.ndarray, mu: float) -> float:
        return obj_ + mu * violation(defects_, viol_)

    w = qp.pack(X, U)
    key = (id(problem), problem.dynamics, problem.dynamics_jacobians, problem.dynamics_hessian, kind == "exact")
    if qp.checked_callbacks != key:  # once per (problem, callbacks) when an MPC reuses its qp
        check_callbacks(problem, X, U, kind == "exact")
        qp.checked_callbacks = key
    X, U, defects, obj, viol = evaluate(w)
    history: list[SQPIteration] = []
    penalty, n_acceptable, memory = 0.0, 0, HessianMemory()
    filt = None
    status, message = SQPStatus.MAX_ITERATIONS, f"stopped after {opts.max_iterations} iterations"
    crossed = np.zeros(qp.n_bounds, dtype=bool)
    start = carried  # rows the next QP starts from: the caller's, then the last QP's active rows
    kkt = None
    for it in range(opts.max_iterations + 1):
        t_asm = time.perf_counter()
        if not (np.all(np.isfinite(defects)) and np.isfinite(obj)):
            status, message = SQPStatus.NONFINITE, "the dynamics or cost returned NaN/inf at the current iterate"
            break
        if it == opts.max_iterations and it > 0 and not opts.final_kkt_measures:
            kkt = None  # not evaluated at the returned iterate (real-time iteration)
            break
        if kind == "finite-difference" and not memory.lagrangian_skipped:  # its Hessian will be needed
            A, B, differences = jacobians_with_differences(problem, X[:-1], U)
        else:
            (A, B), differences = problem.dynamics_jacobians(X[:-1], U), None
        C = qp.constraint_values(A, B)  # the sparse matrix is built only if a backend QP needs it
        grad = qp.gradient(problem, X, U)
        gaps = qp.bound_gaps(w)
        dual = grad + qp.constraint_transpose_product(A, B, lam) + qp.bound_multipliers(z)
        kkt = kkt_measures(defects, viol, dual, lam, z, gaps, qp.bound_soft, rho_soft, opts.multiplier_scale)
        acceptable = kkt.acceptable(opts)
        n_acceptable = n_acceptable + 1 if acceptable else 0
        last = history[-1] if history else None
        if kkt.converged(opts):
            status, message = SQPStatus.CONVERGED, "scaled KKT tolerances met"
            break
        if last is not None and kkt.primal <= opts.tol_primal and last.step_length == 1.0 and (
            last.step_norm <= opts.tol_step and last.damping == 0.0 and last.relaxation == 1.0
        ):
            status, message = SQPStatus.CONVERGED, "full step below tol_step with primal feasibility"
            break
        if n_acceptable >= opts.acceptable_iterations:
            status, message = SQPStatus.ACCEPTABLE, f"acceptable tolerances met at {n_acceptable} consecutive iterates"
            break
        elapsed = time.perf_counter() - t_start
        if opts.max_time is not None and elapsed >= opts.max_time:
            status, message = SQPStatus.TIME_LIMIT, f"time budget of {opts.max_time:g} s used after {it} iterations"
            break
        if it == opts.max_iterations:
            break
        time_left = None if opts.max_time is None else opts.max_time - elapsed

        def blocks_fn(use: str, X=X, U=U, lam=lam, A=A, B=B, differences=differences) -> np.ndarray:
            return lagrangian_blocks(use, problem, X, U, lam, A, B, differences)

        t_qp = time.perf_counter()
        sub = solve_subproblem(qp, problem, opts, blocks_fn, kind, grad, A, B, C, defects, gaps, start | crossed,
                               _qp_kwargs(opts, kkt.residual, time_left), memory)
        relaxation, spent = 1.0, [0, 0.0, 0]  # backend solves, QP time, KKT solves of the relaxed attempts
        while sub.infeasible and relaxation > _MIN_RELAXATION and np.all(
                viol <= _BOUND_TOL * (1.0 + qp.bound_scale[~qp.bound_soft])):
            # linearized constraints inconsistent (Powell, 1978): ask the step to remove only part of the
            # defects; d = 0 is feasible when none is asked, as the iterate meets the bounds
            if opts.max_time is not None and time.perf_counter() - t_start >= opts.max_time:
                break
            spent = [spent[0] + sub.solves, spent[1] + sub.backend_time, spent[2] + sub.kkt_solves]
            relaxation *= 0.5
            left = None if opts.max_time is None else max(opts.max_time - (time.perf_counter() - t_start), 0.0)
            sub = solve_subproblem(qp, problem, opts, blocks_fn, kind, grad, A, B, C, relaxation * defects, gaps,
                                   start | crossed, _qp_kwargs(opts, kkt.residual, left), memory)
        crossed |= sub.crossed
        record = dict(
            iteration=it, cost=obj, merit=merit(obj, defects, viol, penalty), primal_infeasibility=kkt.primal,
            stationarity=kkt.stationarity, complementarity=kkt.complementarity, kkt_residual=kkt.residual,
            step_norm=np.nan, step_length=0.0, penalty=penalty, qp_status=sub.status, qp_solves=sub.solves + spent[0],
            qp_rows=sub.rows, hessian_fallback=kind != "gauss-newton" and sub.hessian == "gauss-newton",
            qp_time=sub.backend_time + spent[1], assembly_time=t_qp - t_asm + sub.assembly_time, line_search_time=0.0,
            hessian=sub.hessian, inertia_delta=sub.delta, convexified=sub.convexified, dual_scale=kkt.dual_scale,
            complementarity_scale=kkt.complementarity_scale, qp_warnings=sub.warnings,
            kkt_solves=sub.kkt_solves + spent[2], active_set=sub.active_set,
            damping=memory.damping if sub.hessian != "gauss-newton" else 0.0, relaxation=relaxation,
        )
        if sub.d is None:
            history.append(SQPIteration(**record))
            if opts.max_time is not None and time.perf_counter() - t_start >= opts.max_time:
                status, message = SQPStatus.TIME_LIMIT, f"time budget of {opts.max_time:g} s used in the QP at {it}"
            else:
                status = SQPStatus.QP_INFEASIBLE if sub.infeasible else SQPStatus.QP_FAILED
                message = f"QP subproblem at iteration {it} not solved by {opts.qp_solver}: {sub.status}"
            break
        d = sub.d
        # ------------------------------------------------------------ line search
        t_ls = time.perf_counter()
        need = opts.penalty_margin * max(np.abs(sub.lam).max(), np.abs(sub.z[~qp.bound_soft]).max(initial=0.0))
        penalty = need if penalty < need else max(need, 0.5 * (penalty + need))
        theta = violation(defects, viol)
        if filt is None:
            filt = Filter.start(theta)
        slope_f = float(grad @ d)
        if rho_soft:
            slope_f += rho_soft * (sub.slack.sum() - problem.state_bound_violation(X).sum())
        phi0 = merit(obj, defects, viol, penalty)
        slope = slope_f - penalty * relaxation * theta  # a relaxed step removes the share tau of the defects
        phi_tol = 1e-12 * max(1.0, abs(phi0))

        def merit_test(alpha_, trial, penalty=penalty, phi0=phi0, slope=slope, phi_tol=phi_tol):
            phi_new = merit(trial[4], trial[3], trial[5], penalty)
            return np.isfinite(phi_new) and phi_new <= phi0 + opts.armijo * alpha_ * min(slope, 0.0) + phi_tol

        def filter_test(alpha_, trial, filt=filt, theta=theta, obj=obj, slope_f=slope_f):
            return filt.acceptable(theta, obj, slope_f, alpha_, violation(trial[3], trial[5]), trial[4])

        tests = [filter_test, merit_test] if opts.globalization == "filter" else [merit_test]
        alpha, used, trial = backtrack(lambda w_: (w_, *evaluate(w_)), w, d, tests, opts.line_search,
                                       opts.backtracking, opts.min_step_length)
        w_new, X_new, U_new, defects_new, obj_new, viol_new = trial
        if alpha >= opts.min_step_length and opts.line_search:
            if tests[used] is filter_test:
                filt.taken(theta, obj, slope_f, alpha)
            else:
                filt = Filter.start(theta)  # the merit step may not be acceptable to the old filter
        record.update(step_norm=float(np.abs(d).max()), step_length=alpha, penalty=penalty, merit=phi0,
                      line_search_time=time.perf_counter() - t_ls)
        history.append(SQPIteration(**record))
        if opts.verbose:
            print(
                f"it {it:3d}  cost {obj:12.6e}  primal {kkt.primal:8.2e}  stat {kkt.stationarity:8.2e}  "
                f"|d| {np.abs(d).max():8.2e}  alpha {alpha:6.4f}  rows {sub.rows:4d}  "
                f"qp {1e3 * sub.backend_time:6.2f} ms"
            )
        if alpha < opts.min_step_length:
            status = SQPStatus.LINE_SEARCH_FAILED
            message = (f"no step along the QP step at iteration {it} acceptable to the "
                       f"{'filter or the merit function' if opts.globalization == 'filter' else 'merit function'}; "
                       "kept the last accepted point")
            break
        memory.stepped(alpha, opts, sub.hessian != "gauss-newton")
        w, X, U, defects, obj, viol = w_new, X_new, U_new, defects_new, obj_new, viol_new
        if sub.active_rows is not None:
            start = sub.active_rows
        lam = lam + alpha * (sub.lam - lam)
        z = z + alpha * (sub.z - z)

    if kkt is not None and status is SQPStatus.LINE_SEARCH_FAILED and kkt.acceptable(opts):
        message = f"acceptable tolerances met where the line search stalled ({message})"
        status = SQPStatus.ACCEPTABLE
    return _result(problem, qp, opts, X, U, lam, z, obj, defects, kkt, status, message, history, crossed, t_start)


def _result(problem, qp, opts, X, U, lam, z, obj, defects, kkt, status, message, history, crossed, t_start):
    gaps = qp.bound_gaps(qp.pack(X, U))
    active = (z > 1e-6 * max(1.0, float(z.max(initial=0.0)))) | (gaps <= 1e-6 * qp.bound_scale)
    bm = qp.bound_multipliers(z)
    primal = kkt.primal if kkt is not None else float(max(np.abs(defects).max(), qp.hard_violation(qp.pack(X, U)).max(
        initial=0.0)))
    unknown = np.nan if kkt is None and history else np.inf  # not evaluated / no iterate evaluated
    return SQPResult(
        states=X.copy(),
        controls=U.copy(),
        status=status,
        message=message,
        iterations=sum(1 for h_ in history if np.isfinite(h_.step_norm)),
        cost=float(obj),
        primal_infeasibility=float(primal) if np.isfinite(primal) else float(np.abs(defects).max()),
        stationarity=kkt.stationarity if kkt is not None else unknown,
        complementarity=kkt.complementarity if kkt is not None else unknown,
        kkt_residual=kkt.residual if kkt is not None else unknown,
        costates=lam.copy(),
        state_bound_multipliers=bm[qp.x_idx],
        control_bound_multipliers=bm[qp.u_idx],
        history=history,
        solve_time=time.perf_counter() - t_start,
        qp_solver=opts.qp_solver,
        working_set=active | crossed,
        dual_scale=kkt.dual_scale if kkt is not None else 1.0,
        complementarity_scale=kkt.complementarity_scale if kkt is not None else 1.0,
    )
