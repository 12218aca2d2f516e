"""Time budget, working sets and the latency split of the SQP (the API an MPC builds on).

No wall-clock assertion: the budget tests use budgets so small (or so large) that the
outcome does not depend on the speed of the machine.
"""

from __future__ import annotations

import numpy as np
import pytest
from solver_systems import double_integrator, double_integrator_with_speed_limit, pendulum

from quadrotor_lib.engine.solver import OCPQP, InvalidInputError, SQPOptions, SQPStatus, solve_sqp


def test_time_budget_returns_the_last_accepted_iterate():
    problem = pendulum()
    result = solve_sqp(problem, options=SQPOptions(max_time=1e-9))
    assert result.status is SQPStatus.TIME_LIMIT and result.status.usable
    assert result.iterations == 0  # the budget was gone before the first QP
    np.testing.assert_allclose(result.states, problem.rollout(np.zeros((problem.horizon, 1))))


def test_generous_time_budget_changes_nothing():
    plain = solve_sqp(pendulum())
    budget = solve_sqp(pendulum(), options=SQPOptions(max_time=3600.0))
    assert budget.status is SQPStatus.CONVERGED and budget.iterations == plain.iterations
    np.testing.assert_allclose(budget.controls, plain.controls, atol=1e-10)


def test_preparation_and_feedback_times():
    result = solve_sqp(pendulum())
    assert result.feedback_time > 0 and result.preparation_time > 0
    assert result.feedback_time + result.preparation_time <= result.solve_time
    assert result.feedback_time == pytest.approx(result.history_array("qp_time").sum())


# --------------------------------------------------------------------------- working sets


def test_working_set_is_returned_and_reused():
    problem = double_integrator_with_speed_limit()
    qp = OCPQP(problem)
    first = solve_sqp(problem, qp=qp)
    assert first.converged
    assert first.working_set.shape == (qp.n_bounds,) and first.working_set.dtype == bool
    # the active bounds are in it: saturated controls and the speed limit
    gaps = qp.bound_gaps(qp.pack(first.states, first.controls))
    assert np.all(first.working_set[gaps < 1e-7])
    # warm start from the optimum with its working set: the first QP already holds those rows
    again = solve_sqp(problem, first.states, first.controls, costate_guess=first.costates, qp=qp,
                      working_set=first.working_set)
    assert again.converged and again.iterations <= 1
    np.testing.assert_allclose(again.controls, first.controls, atol=1e-6)
    with pytest.raises(InvalidInputError, match="working_set"):
        solve_sqp(problem, qp=qp, working_set=np.zeros(3, dtype=bool))


def test_real_time_iteration_keeps_the_bounds_and_carries_the_working_set():
    """Without the line search the step of the backend (every bound row in its QP) stays within the bounds;
    the rows it saturates come back in the working set, which the next real-time iteration starts from."""
    problem = double_integrator()
    options = SQPOptions(hessian="gauss-newton", line_search=False, max_iterations=1, qp_solver="clarabel")
    result = solve_sqp(problem, options=options)
    assert result.iterations == 1 and result.history[0].qp_solves == 1
    qp = OCPQP(problem)
    assert qp.bound_gaps(qp.pack(result.states, result.controls)).min() >= -1e-7
    crossed = result.working_set
    assert crossed.any()  # the unconstrained step saturates some controls
    nxt = solve_sqp(problem, result.states, result.controls, options, costate_guess=result.costates, qp=qp,
                    working_set=crossed)
    assert nxt.history[0].qp_solves == 1 and nxt.history[0].qp_rows >= crossed.sum()
    assert qp.bound_gaps(qp.pack(nxt.states, nxt.controls)).min() >= -1e-7


def test_real_time_iteration_can_skip_the_final_kkt_evaluation():
    """``final_kkt_measures=False`` (the MPC's RTI) changes what is reported, not the step."""
    problem = double_integrator()
    kw = {"hessian": "gauss-newton", "line_search": False, "max_iterations": 1}
    full = solve_sqp(problem, options=SQPOptions(**kw))
    lean = solve_sqp(problem, options=SQPOptions(**kw, final_kkt_measures=False))
    for name in ("states", "controls", "costates", "working_set"):
        np.testing.assert_array_equal(getattr(lean, name), getattr(full, name))
    # the convex problem is solved by one QP: only the full evaluation can tell
    assert full.status == "converged" and lean.status == "max_iterations" and lean.status.usable
    assert np.isnan(lean.stationarity) and np.isnan(lean.kkt_residual) and np.isfinite(full.stationarity)
    assert lean.primal_infeasibility == pytest.approx(full.primal_infeasibility, abs=1e-12)
