"""The elastic phase: an infeasible QP of a problem with hard state bounds (quadrotor_lib.engine.solver.sqp.elastic)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from solver_systems import benchmark_systems as systems

from quadrotor_lib.engine.solver import SQPOptions, SQPStatus, solve_sqp
from quadrotor_lib.engine.solver.sqp import driver, elastic


def _from_zero_controls(problem):
    U = np.zeros((problem.horizon, problem.nu))
    return problem.rollout(U), U


@pytest.fixture(scope="module")
def van_der_pol():
    problem = systems.van_der_pol()
    failed = driver._solve(problem, *_from_zero_controls(problem), SQPOptions())
    return problem, failed


def test_without_the_elastic_phase_the_first_qp_of_the_van_der_pol_problem_is_infeasible(van_der_pol):
    problem, failed = van_der_pol
    assert failed.status is SQPStatus.QP_INFEASIBLE and failed.iterations == 0
    assert elastic.applies(problem, failed)


def test_an_infeasible_first_qp_goes_on_elastically_to_a_point_within_the_bounds():
    problem = systems.van_der_pol()
    result = solve_sqp(problem, *_from_zero_controls(problem))
    assert result.status is SQPStatus.CONVERGED and result.elastic_penalty is not None
    assert problem.state_bound_penalty is None  # the caller's problem is not modified
    assert problem.state_bound_violation(result.states).max() <= SQPOptions().tol_primal
    assert result.cost == pytest.approx(problem.objective(result.states, result.controls))
    assert [h.iteration for h in result.history] == list(range(len(result.history)))


def test_the_elastic_phase_reaches_ipopts_optimum():
    pytest.importorskip("casadi")
    from reference_solvers import IpoptOCP

    problem = systems.van_der_pol()
    X, U = _from_zero_controls(problem)
    result = solve_sqp(problem, X, U)
    ref = IpoptOCP(problem, systems.casadi_dynamics(problem.name), tol=1e-10).solve(
        problem.x0, problem.x_ref, problem.u_ref, X, U)
    assert ref.success and result.converged
    assert np.abs(result.controls - ref.controls).max() < 1e-5


def test_no_feasible_point_near_is_a_status_with_the_violation():
    problem = systems.van_der_pol(x2_min=-0.25)  # the bound cannot be held
    result = solve_sqp(problem, *_from_zero_controls(problem), SQPOptions(max_iterations=500))
    assert result.status is SQPStatus.QP_INFEASIBLE and not result.status.usable
    assert "no feasible point near" in result.message and result.elastic_penalty is not None
    violation = problem.state_bound_violation(result.states).max()
    assert violation > 0.1 and result.primal_infeasibility >= violation  # the user's problem's measure
    assert result.iterations <= 500


def test_a_budget_that_runs_out_outside_the_bounds_is_no_success():
    problem = systems.van_der_pol()
    result = solve_sqp(problem, *_from_zero_controls(problem), SQPOptions(max_iterations=3))
    assert result.status is SQPStatus.MAX_ITERATIONS and result.iterations == 3
    assert "outside the state bounds" in result.message


def test_soft_bounds_and_feasible_qps_never_start_the_elastic_phase():
    problem = systems.unicycle()
    result = solve_sqp(problem, *_from_zero_controls(problem), SQPOptions(max_iterations=3))
    assert result.elastic_penalty is None
    soft = replace(systems.van_der_pol(), state_bound_penalty=10.0)
    failed = replace(result, status=SQPStatus.QP_INFEASIBLE)
    assert not elastic.applies(soft, failed) and elastic.applies(systems.van_der_pol(), failed)


class _Scripted:
    """A stand-in for one SQP solve: the penalized solves end ``outside`` the bounds with ``status`` after
    ``iterations`` iterations, in the order of ``script``; the hard solve ends ``hard``."""

    def __init__(self, problem, failed, script, hard=SQPStatus.CONVERGED):
        self.problem, self.failed, self.script, self.hard = problem, failed, iter(script), hard
        self.prices, self.budgets = [], []

    def __call__(self, prob, X, U, options, costate_guess=None, qp=None, working_set=None):
        self.budgets.append(options.max_iterations)
        if prob.state_bound_penalty is None:
            return replace(self.failed, status=self.hard, iterations=1, history=[], message=str(self.hard))
        outside, status, iterations = next(self.script)
        self.prices.append(prob.state_bound_penalty)
        states = self.failed.states.copy()
        states[1:, 1] = self.problem.x_min[1:, 1] - outside
        return replace(self.failed, states=states, status=status, iterations=iterations, history=[],
                       message=str(status), primal_infeasibility=0.0, kkt_residual=0.0)


def _recover(van_der_pol, script, hard=SQPStatus.CONVERGED, **options):
    problem, failed = van_der_pol
    solve = _Scripted(problem, failed, script, hard)
    return elastic.recover(problem, failed, SQPOptions(**options), solve), solve


def test_the_price_rises_while_each_raise_halves_the_violation(van_der_pol):
    ok = SQPStatus.CONVERGED
    result, solve = _recover(van_der_pol, [(1.0, ok, 1), (0.4, ok, 1), (0.0, ok, 1)])
    assert np.allclose(np.array(solve.prices) / solve.prices[0], [1.0, elastic.RAISE, elastic.RAISE**2])
    assert result.status is SQPStatus.CONVERGED and result.iterations == 4  # three penalized, one hard
    assert result.elastic_penalty == solve.prices[-1]


def test_the_phases_share_the_iteration_budget(van_der_pol):
    """Each price gets a share of what is left for the prices to come; the hard phase gets the rest."""
    result, solve = _recover(van_der_pol, [(0.0, SQPStatus.CONVERGED, 4)], max_iterations=100)
    assert solve.budgets == [100 // (elastic.MAX_RAISES + 1), 96] and result.iterations == 5
    ok = SQPStatus.CONVERGED
    _, solve = _recover(van_der_pol, [(1.0, ok, 10), (0.4, ok, 10), (0.0, ok, 10)], max_iterations=100)
    assert solve.budgets == [20, 90 // 4, 80 // 3, 70]


def test_below_the_least_share_the_phase_gets_the_whole_budget(van_der_pol):
    """With too few iterations for a share of MIN_SHARE, a spent penalized solve is no evidence of infeasibility."""
    spent = SQPStatus.MAX_ITERATIONS
    result, solve = _recover(van_der_pol, [(1.0, spent, 4)], max_iterations=4)
    assert solve.budgets == [4] and result.status is SQPStatus.MAX_ITERATIONS


def test_a_penalized_solve_that_spends_its_share_still_meets_the_stall_test(van_der_pol):
    """A penalized solve that cycles spends its share, not the budget: the next price decides."""
    spent = SQPStatus.MAX_ITERATIONS
    result, solve = _recover(van_der_pol, [(1.0, spent, 20), (0.9, spent, 20)], max_iterations=100)
    assert result.status is SQPStatus.QP_INFEASIBLE and result.iterations == 40 and len(solve.prices) == 2


def test_a_stalled_violation_ends_infeasible_at_the_least_violating_point(van_der_pol):
    ok = SQPStatus.CONVERGED
    result, solve = _recover(van_der_pol, [(0.3, ok, 1), (0.9, ok, 1)])
    problem = van_der_pol[0]
    assert result.status is SQPStatus.QP_INFEASIBLE and len(solve.prices) == 2
    assert problem.state_bound_violation(result.states).max() == pytest.approx(0.3)
    assert result.elastic_penalty == solve.prices[0] and result.primal_infeasibility == pytest.approx(0.3)


def test_raises_that_run_out_end_infeasible_not_converged(van_der_pol):
    ok = SQPStatus.CONVERGED
    result, solve = _recover(van_der_pol, [(v, ok, 1) for v in (1.0, 0.4, 0.1, 0.04, 0.01)])
    assert result.status is SQPStatus.QP_INFEASIBLE and len(solve.prices) == elastic.MAX_RAISES + 1
    assert van_der_pol[0].state_bound_violation(result.states).max() == pytest.approx(0.01)


def test_a_budget_spent_by_a_penalized_solve_outside_the_bounds_is_no_success(van_der_pol):
    result, _ = _recover(van_der_pol, [(1.0, SQPStatus.CONVERGED, 3)], max_iterations=3)
    assert result.status is SQPStatus.MAX_ITERATIONS and "outside the state bounds" in result.message


def test_a_failed_penalized_solve_keeps_its_status(van_der_pol):
    result, _ = _recover(van_der_pol, [(1.0, SQPStatus.QP_FAILED, 2)])
    assert result.status is SQPStatus.QP_FAILED and "in the elastic phase" in result.message


def test_a_failed_hard_phase_returns_the_penalized_solution_within_the_bounds(van_der_pol):
    result, _ = _recover(van_der_pol, [(0.0, SQPStatus.CONVERGED, 2)], hard=SQPStatus.QP_INFEASIBLE)
    assert result.status is SQPStatus.CONVERGED and "the hard problem from it ended qp_infeasible" in result.message
    assert van_der_pol[0].state_bound_violation(result.states).max() == 0.0
