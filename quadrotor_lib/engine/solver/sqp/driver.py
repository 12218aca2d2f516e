r"""The SQP loop :func:`solve_sqp`.

Each iteration linearizes the problem at :math:`(w, \lambda, z)` (:mod:`~.linearization`),
tests for termination (:mod:`~quadrotor_lib.engine.solver.sqp.kkt`), solves the QP subproblem with the Hessian
safeguards (:mod:`~quadrotor_lib.engine.solver.sqp.hessian_policy`, through the QP method the options choose,
:func:`~quadrotor_lib.engine.solver.qp.make_qp_solver`) and takes a step :math:`w \leftarrow w + \alpha d`,
:math:`(\lambda, z) \leftarrow (\lambda, z) + \alpha\,(\lambda_{QP} - \lambda, z_{QP} - z)` with
:math:`\alpha` from the line search (:mod:`~quadrotor_lib.engine.solver.sqp.globalization`). When the linearized
constraints are inconsistent (an infeasible QP) at an iterate within the bounds, the QP asks for only
a share of the defects, :math:`C d = \tau b`, :math:`\tau = 1/2, 1/4, \dots` (Powell, 1978); a QP that
stays infeasible, with hard state bounds, starts the elastic phase (:mod:`~quadrotor_lib.engine.solver.sqp.elastic`).

Timing (as acados reports it): per iteration, *preparation* (``assembly_time``: dynamics,
Jacobians, Hessian, KKT measures, QP data) and *feedback* (``qp_time``: the QP solves).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ...ocp import OptimalControlProblem
from ..errors import InvalidInputError
from ..qp import OCPQP, QPEffort, QPSolver, QPStatus, make_qp_solver, with_faults
from . import elastic
from .globalization import LineSearch
from .hessian import resolve_hessian
from .hessian_policy import HessianPolicy, Step
from .inputs import check_callbacks, initial_guess
from .kkt import KKTMeasures
from .linearization import Linearization, Point, evaluate, linearize
from .options import SQPOptions
from .results import SQPIteration, SQPResult
from .status import SQPStatus

__all__ = ["solve_sqp"]

_MIN_RELAXATION = 2.0**-10  # smallest share of the defects an inconsistent QP is relaxed to
_BOUND_TOL = 1e-9  # a hard-bound violation below this (times 1 + the bound's scale) counts as none


@dataclass
class _Run:
    """One solve's fixed context and the state that is not the iterate."""

    policy: HessianPolicy
    t_start: float
    start: np.ndarray  # rows the next QP starts from: the caller's, then the last QP's active rows
    history: list[SQPIteration] = field(default_factory=list)

    @property
    def opts(self) -> SQPOptions:
        return self.policy.opts

    def elapsed(self) -> float:
        return time.perf_counter() - self.t_start

    def out_of_time(self) -> bool:
        return self.opts.max_time is not None and self.elapsed() >= self.opts.max_time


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
    """Solve an :class:`~quadrotor_lib.engine.ocp.OptimalControlProblem` by sequential quadratic programming.

    Parameters
    ----------
    problem : OptimalControlProblem
        The problem; it is not modified.
    x_guess, u_guess : ndarray, shapes (N+1, nx) and (N, nu), optional
        Initial states and controls. Default controls: ``u_ref`` clipped to the bounds; default
        states: the rollout of the controls from ``x0``, or ``x_ref`` if that is not finite.
    options : SQPOptions, optional
        Solver settings.
    costate_guess : ndarray, shape (N+1, nx), optional
        Initial multipliers of the dynamics (warm start of a Lagrangian Hessian).
    qp : OCPQP, optional
        A prebuilt QP structure for this problem's sizes and bounds (reused by an MPC).
    working_set : ndarray of bool, shape (qp.n_bounds,), optional
        Bound rows the first QP starts from, e.g. a previous :attr:`SQPResult.working_set` shifted by
        :meth:`OCPQP.shift_working_set`; later QPs start from the rows active in the QP before them.

    Returns
    -------
    SQPResult
        Never raises on a solver failure: the status says what happened (after the elastic phase of
        :mod:`~quadrotor_lib.engine.solver.sqp.elastic` when a QP was infeasible). Raises
        :class:`~quadrotor_lib.engine.solver.InvalidInputError` on bad guesses or callback shapes; errors
        inside the user's callbacks propagate unchanged.
    """
    result = _solve(problem, x_guess, u_guess, options, costate_guess=costate_guess, qp=qp,
                    working_set=working_set)
    if elastic.applies(problem, result):
        result = elastic.recover(problem, result, options or SQPOptions(), _solve, qp)
    return result


def _solve(problem: OptimalControlProblem, x_guess: np.ndarray | None, u_guess: np.ndarray | None,
           options: SQPOptions | None, *, costate_guess: np.ndarray | None = None, qp: OCPQP | None = None,
           working_set: np.ndarray | None = None) -> SQPResult:
    """One SQP solve (the loop of the module docstring), without the elastic phase."""
    run, point, lam = _start(problem, options, qp, working_set, x_guess=x_guess, u_guess=u_guess,
                             costate_guess=costate_guess)
    opts, qp, policy = run.opts, run.policy.qp, run.policy
    z = np.zeros(qp.n_bounds)
    search = LineSearch(opts, point)
    status, message = SQPStatus.MAX_ITERATIONS, f"stopped after {opts.max_iterations} iterations"
    kkt, n_acceptable = None, 0
    for it in range(opts.max_iterations + 1):
        t_asm = time.perf_counter()
        if not point.finite:
            status, message = SQPStatus.NONFINITE, "the dynamics or the cost returned NaN/inf at the current iterate"
            break
        if it == opts.max_iterations and it > 0 and not opts.final_kkt_measures:
            kkt = None  # not evaluated at the returned iterate (real-time iteration)
            break
        lin = linearize(problem, qp, point, lam, z, multiplier_scale=opts.multiplier_scale, differences=(
            policy.kind == "finite-difference" and not policy.lagrangian_skipped and lam[1:].any()))
        kkt = lin.kkt
        n_acceptable = n_acceptable + 1 if kkt.acceptable(opts) else 0
        stop = _termination(run, kkt, n_acceptable, it)
        if stop is not None:
            status, message = stop
            break
        if it == opts.max_iterations:
            break
        t_qp = time.perf_counter()
        step, relaxation, earlier = _qp_step(run, lin)
        sol, timing = step.solution, {"preparation": t_qp - t_asm, "line_search": 0.0}
        if not step.ok:
            run.history.append(_record(run, lin, step, relaxation=relaxation, earlier=earlier, search=search,
                                       timing=timing))
            status, message = _qp_failure(run, step, it)
            break
        t_ls = time.perf_counter()
        search.raise_penalty(max(np.abs(sol.lam).max(), np.abs(sol.z[~qp.bound_soft]).max(initial=0.0)))
        alpha, trial, phi0 = search.search(point, sol.step, _slope(lin, sol, problem), relaxation,
                                           lambda w_: evaluate(problem, qp, w_))
        timing["line_search"] = time.perf_counter() - t_ls
        run.history.append(_record(run, lin, step, relaxation=relaxation, earlier=earlier, search=search, timing=timing,
                                   alpha=alpha, merit=phi0))
        if opts.verbose:
            _print(run.history[-1])
        if alpha < opts.min_step_length:
            test = "filter or the merit function" if opts.globalization == "filter" else "merit function"
            status = SQPStatus.LINE_SEARCH_FAILED
            message = (f"no step along the QP step at iteration {it} acceptable to the {test}; "
                       "kept the last accepted point")
            break
        policy.stepped(alpha, step.lagrangian)
        point = trial
        if sol.active is not None:
            run.start = sol.active
        lam = lam + alpha * (sol.lam - lam)
        z = z + alpha * (sol.z - z)
    if kkt is not None and status is SQPStatus.LINE_SEARCH_FAILED and kkt.acceptable(opts):
        status, message = SQPStatus.ACCEPTABLE, f"acceptable tolerances met where the line search stalled ({message})"
    return _result(run, point, (lam, z), kkt, status, message)


def _print(h: SQPIteration) -> None:
    """One line of ``verbose`` output for the iteration ``h``."""
    print(f"it {h.iteration:3d}  cost {h.cost:12.6e}  primal {h.primal_infeasibility:8.2e}  "
          f"stat {h.stationarity:8.2e}  |d| {h.step_norm:8.2e}  alpha {h.step_length:6.4f}  rows {h.qp_rows:4d}  "
          f"qp {1e3 * h.qp_time:6.2f} ms")


def _start(problem, options, qp, working_set, **guesses) -> tuple[_Run, Point, np.ndarray]:
    """Check the arguments; the run, the first point and the first multipliers."""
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
    carried = np.zeros(qp.n_bounds, dtype=bool) if working_set is None else np.array(working_set, dtype=bool)
    if carried.shape != (qp.n_bounds,):
        raise InvalidInputError(f"working_set must have shape ({qp.n_bounds},), got {carried.shape}")
    X, U, lam = initial_guess(problem, guesses["x_guess"], guesses["u_guess"], guesses["costate_guess"])
    key = (id(problem), problem.dynamics, problem.dynamics_jacobians, problem.dynamics_hessian, kind == "exact")
    if qp.checked_callbacks != key:  # once per problem, callbacks and Hessian kind when an MPC reuses its qp
        check_callbacks(problem, X, U, kind == "exact")
        qp.checked_callbacks = key
    solver = opts.qp_solver if isinstance(opts.qp_solver, QPSolver) else make_qp_solver(opts.qp_solver)
    run = _Run(HessianPolicy(problem, qp, opts, kind, with_faults(solver)), t_start, carried)
    return run, evaluate(problem, qp, qp.pack(X, U)), lam


def _termination(run: _Run, kkt: KKTMeasures, n_acceptable: int, it: int) -> tuple[SQPStatus, str] | None:
    """The status to stop with at this iterate, or None to go on."""
    opts, last = run.opts, run.history[-1] if run.history else None
    if kkt.converged(opts):
        return SQPStatus.CONVERGED, "scaled KKT tolerances met"
    if last is not None and kkt.primal <= opts.tol_primal and last.step_length == 1.0 and (
        last.step_norm <= opts.tol_step and last.damping == 0.0 and last.relaxation == 1.0
    ):
        return SQPStatus.CONVERGED, "full step below tol_step with primal feasibility"
    if n_acceptable >= opts.acceptable_iterations:
        return SQPStatus.ACCEPTABLE, f"acceptable tolerances met at {n_acceptable} consecutive iterates"
    if run.out_of_time():
        return SQPStatus.TIME_LIMIT, f"time budget of {opts.max_time:g} s used after {it} iterations"
    return None


def _qp_step(run: _Run, lin: Linearization) -> tuple[Step, float, QPEffort]:
    """The subproblem's step; when its QP is infeasible at an iterate within the bounds, the QP asking for
    :math:`\\tau = 1/2, 1/4, \\dots` of the defects. Returns the step, :math:`\\tau` and the effort of the
    attempts before it."""
    opts, qp = run.opts, run.policy.qp
    left = None if opts.max_time is None else opts.max_time - run.elapsed()
    step = run.policy.step(lin, lin.defects, working_set=run.start, time_limit=left)
    relaxation, earlier = 1.0, QPEffort()
    within_bounds = np.all(lin.point.violation <= _BOUND_TOL * (1.0 + qp.bound_scale[~qp.bound_soft]))
    while step.solution.status is QPStatus.INFEASIBLE and relaxation > _MIN_RELAXATION and within_bounds:
        if run.out_of_time():
            break
        earlier += step.solution.effort
        relaxation *= 0.5
        left = None if opts.max_time is None else max(opts.max_time - run.elapsed(), 0.0)
        step = run.policy.step(lin, relaxation * lin.defects, working_set=run.start, time_limit=left)
    return step, relaxation, earlier


def _record(run: _Run, lin: Linearization, step: Step, *, relaxation: float, earlier: QPEffort, search: LineSearch,
            timing: dict, alpha: float = 0.0, merit: float | None = None) -> SQPIteration:
    """This iteration's record, built once the line search is done: its step length ``alpha`` and the ``merit``
    at its start (None after a failed QP, which has no step)."""
    kkt, sol, policy = lin.kkt, step.solution, run.policy
    effort = earlier + sol.effort
    return SQPIteration(
        iteration=len(run.history), cost=lin.point.cost,
        merit=lin.point.merit(search.penalty) if merit is None else merit, primal_infeasibility=kkt.primal,
        stationarity=kkt.stationarity, complementarity=kkt.complementarity, kkt_residual=kkt.residual,
        step_norm=float(np.abs(sol.step).max()) if merit is not None else np.nan, step_length=alpha,
        penalty=search.penalty, qp_status=sol.reason, qp_solves=effort.solves, qp_rows=sol.rows,
        hessian_fallback=policy.kind != "gauss-newton" and not step.lagrangian, qp_time=effort.time,
        assembly_time=timing["preparation"] + step.assembly_time, line_search_time=timing["line_search"],
        hessian=step.hessian, inertia_delta=step.delta, convexified=step.convexified, dual_scale=kkt.dual_scale,
        complementarity_scale=kkt.complementarity_scale, qp_warnings=list(sol.warnings),
        kkt_solves=effort.kkt_solves, active_set=sol.solved and sol.method == "active-set",
        damping=policy.damping if step.lagrangian else 0.0, relaxation=relaxation,
    )


def _qp_failure(run: _Run, step: Step, it: int) -> tuple[SQPStatus, str]:
    if run.out_of_time():
        return SQPStatus.TIME_LIMIT, f"time budget of {run.opts.max_time:g} s used in the QP at {it}"
    status = SQPStatus.QP_INFEASIBLE if step.solution.status is QPStatus.INFEASIBLE else SQPStatus.QP_FAILED
    return status, f"QP subproblem at iteration {it} not solved by {run.policy.solver.name}: {step.solution.reason}"


def _slope(lin: Linearization, sol, problem: OptimalControlProblem) -> float:
    """Directional derivative of the objective along the step (the soft rows' penalty included)."""
    slope = float((lin.gradient * sol.step).sum())  # not a BLAS dot, whose kernel depends on the CPU
    if lin.rho:
        slope += lin.rho * (sol.slack.sum() - problem.state_bound_violation(lin.point.X).sum())
    return slope


def _result(run: _Run, point: Point, multipliers, kkt: KKTMeasures | None, status: SQPStatus,
            message: str) -> SQPResult:
    qp, (lam, z) = run.policy.qp, multipliers
    gaps = qp.bound_gaps(point.w)
    active = (z > 1e-6 * max(1.0, float(z.max(initial=0.0)))) | (gaps <= 1e-6 * qp.bound_scale)
    bm = qp.bound_multipliers(z)
    primal = kkt.primal if kkt is not None else float(max(np.abs(point.defects).max(), point.violation.max(
        initial=0.0)))
    unknown = np.nan if kkt is None and run.history else np.inf  # not evaluated / no iterate evaluated
    measure = {name: getattr(kkt, name) if kkt is not None else unknown
               for name in ("stationarity", "complementarity")}
    return SQPResult(
        states=point.X.copy(), controls=point.U.copy(), status=status, message=message,
        iterations=sum(1 for h_ in run.history if np.isfinite(h_.step_norm)), cost=float(point.cost),
        primal_infeasibility=float(primal) if np.isfinite(primal) else float(np.abs(point.defects).max()),
        kkt_residual=kkt.residual if kkt is not None else unknown, **measure, costates=lam.copy(),
        state_bound_multipliers=bm[qp.x_idx], control_bound_multipliers=bm[qp.u_idx], history=run.history,
        solve_time=run.elapsed(), qp_solver=run.policy.solver.name, working_set=active,
        dual_scale=kkt.dual_scale if kkt is not None else 1.0,
        complementarity_scale=kkt.complementarity_scale if kkt is not None else 1.0,
        final_iterate_is_new=not run.history or run.history[-1].step_length >= run.opts.min_step_length,
    )
