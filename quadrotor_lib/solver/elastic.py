r"""The elastic phase: a solve whose QP is infeasible goes on with the state bounds penalized.

A QP of the SQP can be infeasible where the problem is not: linearized at a guess far from the
bounds, the dynamics and the control bounds may not reach a hard state bound at some knot. As in
SNOPT's elastic mode and Fletcher's S:math:`\ell_1`QP, the solve then goes on with the state bounds
*soft*, priced by the exact L1 penalty of :mod:`~quadrotor_lib.ocp`,
:math:`\rho \sum_k \|\max(0, \underline x_k - x_k, x_k - \overline x_k)\|_1`, whose QPs are always
feasible (the states follow from the controls). For :math:`\rho` above the bound multipliers of a
solution, the penalized problem's minimizers within the bounds are those of the hard problem.

From :math:`\rho_0 = 1 + \|\nabla J(w_0)\|_\infty` (the cost's gradient at the point where the QP
failed) the price is multiplied by ``RAISE`` while the penalized solution still violates the bounds,
at most ``MAX_RAISES`` times; the hard problem is then solved from the first penalized solution within
the bounds (violation at most ``tol_primal``), from its working set. A raise that does not halve the violation means no
feasible point is near: the solve stops ``QP_INFEASIBLE`` at the least violating point, and says by
how much it violates the bounds. The phases share the options' iteration and time budgets.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..ocp import OptimalControlProblem
from .options import SQPOptions
from .qp import OCPQP
from .results import SQPResult
from .status import SQPStatus

__all__ = ["MAX_RAISES", "RAISE", "applies", "recover"]

RAISE = 10.0  # factor of each raise of the price
MAX_RAISES = 4  # raises of the price before the violation counts as the problem's


def applies(problem: OptimalControlProblem, result: SQPResult) -> bool:
    """True when ``result`` stopped at an infeasible QP of a problem with hard finite state bounds."""
    if result.status is not SQPStatus.QP_INFEASIBLE or problem.state_bound_penalty is not None:
        return False
    return any(b is not None and np.isfinite(b).any() for b in (problem.x_min, problem.x_max))


def recover(problem: OptimalControlProblem, failed: SQPResult, options: SQPOptions,
            solve: Callable[..., SQPResult], qp: OCPQP | None = None) -> SQPResult:
    """The elastic phase (module docstring) after the solve ``failed``; ``solve(problem, X, U, options,
    costate_guess=..., qp=..., working_set=...)`` is one SQP solve, ``qp`` the caller's structure of ``problem``
    (None: built). Returns the last solve's result with the counts of all phases."""
    t0 = time.perf_counter() - failed.solve_time
    soft_qp = None  # the penalized problem's structure, the same for every price
    gradient = problem.cost.gradient(failed.states, failed.controls)
    parts, rho, violation = [failed], 1.0 + max(np.abs(g).max(initial=0.0) for g in gradient), np.inf
    for _ in range(MAX_RAISES + 1):
        budget = _remaining(options, parts, t0)
        if budget is None:
            break
        penalized = replace(problem, state_bound_penalty=rho)
        soft_qp = soft_qp or OCPQP(penalized)
        soft = solve(penalized, parts[-1].states, parts[-1].controls, budget, costate_guess=parts[-1].costates,
                     qp=soft_qp, working_set=parts[-1].working_set if len(parts) > 1 else None)
        parts.append(soft)
        reached = float(problem.state_bound_violation(soft.states).max(initial=0.0))
        if reached <= options.tol_primal:
            budget = _remaining(options, parts, t0)
            if budget is not None:
                parts.append(solve(problem, soft.states, soft.controls, budget, costate_guess=soft.costates, qp=qp,
                                   working_set=soft.working_set))
            return _combined(parts, rho, t0, parts[-1].status, parts[-1].message)
        if soft.status in (SQPStatus.MAX_ITERATIONS, SQPStatus.TIME_LIMIT):
            return _combined(parts, rho, t0, soft.status, f"{soft.message} in the elastic phase, {reached:.3g} "
                                                          "outside the state bounds")
        if not soft.success or reached > 0.5 * violation:
            return _combined(parts, rho, t0, SQPStatus.QP_INFEASIBLE, f"no feasible point near: the elastic phase "
                                                                       f"ended {reached:.3g} outside the state bounds")
        violation, rho = reached, RAISE * rho
    last = parts[-1]
    return _combined(parts, rho, t0, last.status if len(parts) > 1 else SQPStatus.QP_INFEASIBLE,
                     f"{last.message}; the iteration or time budget ended the elastic phase")


def _remaining(options: SQPOptions, parts: list[SQPResult], t0: float) -> SQPOptions | None:
    """The options of the next phase: what is left of the iteration and time budgets (None: nothing)."""
    left = options.max_iterations - sum(p.iterations for p in parts)
    if left < 1 or (options.max_time is not None and time.perf_counter() - t0 >= options.max_time):
        return None
    time_left = None if options.max_time is None else options.max_time - (time.perf_counter() - t0)
    return replace(options, max_iterations=left, max_time=time_left)


def _combined(parts: list[SQPResult], rho: float, t0: float, status: SQPStatus, message: str) -> SQPResult:
    """The last phase's result with every phase's iterations, history and time, ``status`` and ``message``
    (with the last price and the failure that started the phase)."""
    history, offset = [], 0
    for part in parts:
        history += [replace(h, iteration=offset + h.iteration) for h in part.history]
        offset += len(part.history)
    message = f"{message} (elastic phase at rho = {rho:.3g}, after: {parts[0].message})"
    return replace(parts[-1], status=status, message=message, iterations=sum(p.iterations for p in parts),
                   history=history, solve_time=time.perf_counter() - t0, elastic_penalty=rho)
