r"""The elastic phase: a solve whose QP is infeasible goes on with the state bounds penalized.

A QP of the SQP can be infeasible where the problem is not: linearized at a guess far from the
bounds, the dynamics and the control bounds may not reach a hard state bound at some knot. As in
SNOPT's elastic mode and Fletcher's S\ :math:`\ell_1`\ QP, the solve then goes on with the state bounds
*soft*, priced by the exact L1 penalty of :mod:`~quadrotor_lib.engine.ocp`,
:math:`\rho \sum_k \|\max(0, \underline x_k - x_k, x_k - \overline x_k)\|_1`, whose QPs are always
feasible (the states follow from the controls). For :math:`\rho` above the bound multipliers of a
solution, the penalized problem's minimizers within the bounds are those of the hard problem.

From :math:`\rho_0 = 1 + \|\nabla J(w_0)\|_\infty` (the cost's gradient at the point where the QP
failed) the price is multiplied by ``RAISE`` while the penalized solution still violates the bounds,
at most ``MAX_RAISES`` times; from the first penalized solution within the bounds (violation at most
``tol_primal``) the hard problem is solved, from its working set (when that fails, the penalized
solution is returned). The solve stops ``QP_INFEASIBLE`` at the least violating penalized solution
when a raise does not halve the violation or the raises run out (no feasible point near); a penalized
solve that fails keeps its status, and a budget that runs out outside the bounds gives
``MAX_ITERATIONS`` or ``TIME_LIMIT``: a success status always means a point within the bounds. The
phases share the options' iteration and time budgets: each price gets an equal share of the iterations
left for the prices still to come (a penalized solve that cycles cannot spend the stall test's budget;
all that is left when a share would be below ``MIN_SHARE``), the hard phase the rest. The result's cost
and primal infeasibility are the hard problem's (the violation of the bounds included).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ...ocp import OptimalControlProblem
from ..qp import OCPQP
from .options import SQPOptions
from .results import SQPResult
from .status import SQPStatus

__all__ = ["MAX_RAISES", "MIN_SHARE", "RAISE", "applies", "recover"]

RAISE = 10.0  # factor of each raise of the price
MAX_RAISES = 4  # raises of the price before the violation counts as the problem's
MIN_SHARE = 10  # fewer iterations a price are no evidence for the stall test: the phase then gets all that is left


def applies(problem: OptimalControlProblem, result: SQPResult) -> bool:
    """True when ``result`` stopped at an infeasible QP of a problem with hard finite state bounds on
    :math:`x_1, \\dots, x_N` (those of :math:`x_0` make no QP row)."""
    if result.status is not SQPStatus.QP_INFEASIBLE or problem.state_bound_penalty is not None:
        return False
    return any(b is not None and np.isfinite(b[1:]).any() for b in (problem.x_min, problem.x_max))


def recover(problem: OptimalControlProblem, failed: SQPResult, options: SQPOptions,
            solve: Callable[..., SQPResult], qp: OCPQP | None = None) -> SQPResult:
    """The elastic phase of the module docstring.

    Parameters
    ----------
    problem : OptimalControlProblem
        The user's problem (hard state bounds); not modified.
    failed : SQPResult
        The solve that stopped ``QP_INFEASIBLE``.
    options : SQPOptions
        The user's options; the phases share their ``max_iterations`` and ``max_time``.
    solve : callable
        ``solve(problem, X, U, options, costate_guess=..., qp=..., working_set=...)``, one SQP solve.
    qp : OCPQP, optional
        The caller's structure of ``problem``, for the hard phase.

    Returns
    -------
    SQPResult
        The last phase's result (or the least violating penalized one) with every phase's iterations,
        history and time; :attr:`~quadrotor_lib.engine.solver.SQPResult.elastic_penalty` is the price of the
        penalized solve it comes from, or leads to.
    """
    t0 = time.perf_counter() - failed.solve_time
    parts, penalized = [failed], []  # every solve; (violation, solve, price) of the penalized ones
    rho = 1.0 + max(np.abs(g).max(initial=0.0) for g in problem.cost.gradient(failed.states, failed.controls))
    soft_qp = None  # the penalized problem's structure, the same for every price
    for _ in range(MAX_RAISES + 1):
        priced = replace(problem, state_bound_penalty=rho)
        soft_qp = soft_qp or OCPQP(priced)
        budget = _remaining(options, parts, t0, shares=MAX_RAISES + 1 - len(penalized))
        if budget is None:
            return _out_of_budget(problem, parts, penalized, t0, options)
        soft = solve(priced, parts[-1].states, parts[-1].controls, budget, costate_guess=parts[-1].costates,
                     qp=soft_qp, working_set=parts[-1].working_set if penalized else None)
        parts.append(soft)
        reached = float(problem.state_bound_violation(soft.states).max(initial=0.0))
        penalized.append((reached, soft, rho))
        if reached <= options.tol_primal and soft.status.usable:
            budget = _remaining(options, parts, t0)
            hard = None if budget is None else solve(problem, soft.states, soft.controls, budget,
                                                     costate_guess=soft.costates, qp=qp, working_set=soft.working_set)
            if hard is not None and hard.status.usable:
                return _combined(problem, parts + [hard], (0.0, hard, rho), t0, hard.status, hard.message)
            return _combined(problem, parts if hard is None else parts + [hard], penalized[-1], t0, soft.status,
                             f"{soft.message} (the penalized solution, within the bounds"
                             f"{'' if hard is None else ': the hard problem from it ended ' + hard.status.value})")
        spent = soft.status in (SQPStatus.MAX_ITERATIONS, SQPStatus.TIME_LIMIT)  # its share, or the whole budget
        if spent and _remaining(options, parts, t0) is None:
            return _combined(problem, parts, penalized[-1], t0, soft.status,
                             f"{soft.message} in the elastic phase, {reached:.3g} outside the state bounds")
        if not (soft.success or spent):
            return _combined(problem, parts, penalized[-1], t0, soft.status, f"{soft.message} in the elastic phase")
        if len(penalized) > 1 and reached > 0.5 * penalized[-2][0]:
            break
        rho *= RAISE
    least = min(penalized, key=lambda entry: entry[0])
    return _combined(problem, parts, least, t0, SQPStatus.QP_INFEASIBLE,
                     f"no feasible point near: the elastic phase ended {least[0]:.3g} outside the state bounds")


def _out_of_budget(problem: OptimalControlProblem, parts: list[SQPResult], penalized: list, t0: float,
                   options: SQPOptions) -> SQPResult:
    """The budget ran out before the next penalized solve: the last one (or the failed solve) with the status
    of the budget."""
    out_of_time = options.max_time is not None and time.perf_counter() - t0 >= options.max_time
    status = SQPStatus.TIME_LIMIT if out_of_time else SQPStatus.MAX_ITERATIONS
    if not penalized:
        return _combined(problem, parts, None, t0, SQPStatus.QP_INFEASIBLE, "no budget left for the elastic phase")
    what = status.value.replace("_", " ")
    return _combined(problem, parts, penalized[-1], t0, status,
                     f"the {what} ended the elastic phase {penalized[-1][0]:.3g} outside the state bounds")


def _remaining(options: SQPOptions, parts: list[SQPResult], t0: float, shares: int = 1) -> SQPOptions | None:
    """The options of the next phase: what is left of the time budget and a ``shares``-th of what is left of
    the iteration budget (all of it when a share would be below ``MIN_SHARE``; None: nothing left)."""
    left = options.max_iterations - sum(p.iterations for p in parts)
    time_left = None if options.max_time is None else options.max_time - (time.perf_counter() - t0)
    if left < 1 or (time_left is not None and time_left <= 0.0):
        return None
    share = left // shares if left // shares >= MIN_SHARE else left
    return replace(options, max_iterations=share, max_time=time_left)


def _combined(problem: OptimalControlProblem, parts: list[SQPResult], chosen: tuple | None, t0: float,
              status: SQPStatus, message: str) -> SQPResult:
    """``chosen`` ``(violation, result, price)`` (None: the failed solve) with every phase's iterations, history
    and time, ``status`` and ``message`` (with the price and the failure that started the phase); the cost and the
    primal infeasibility of the user's problem (a penalized result's hide the violation)."""
    violation, result, rho = chosen if chosen is not None else (0.0, parts[0], None)
    history, offset = [], 0
    for part in parts:
        history += [replace(h, iteration=offset + h.iteration) for h in part.history]
        offset += len(part.history)
    price = "" if rho is None else f"elastic phase at rho = {rho:.3g}, "
    return replace(result, status=status, message=f"{message} ({price}after: {parts[0].message})",
                   iterations=sum(p.iterations for p in parts), history=history,
                   solve_time=time.perf_counter() - t0, elastic_penalty=rho,
                   cost=float(problem.objective(result.states, result.controls)),
                   primal_infeasibility=max(result.primal_infeasibility, violation),
                   kkt_residual=max(result.kkt_residual, violation))
