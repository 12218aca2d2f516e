"""The elastic phase: an infeasible QP of a problem with hard state bounds (quadrotor_lib.solver.elastic)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from solver_systems import benchmark_systems as systems

from quadrotor_lib.solver import SQPOptions, SQPStatus, driver, elastic, solve_sqp


def _from_zero_controls(problem):
    U = np.zeros((problem.horizon, problem.nu))
    return problem.rollout(U), U


def test_without_the_elastic_phase_the_first_qp_of_the_van_der_pol_problem_is_infeasible():
    problem = systems.van_der_pol()
    result = driver._solve(problem, *_from_zero_controls(problem), SQPOptions())
    assert result.status is SQPStatus.QP_INFEASIBLE and result.iterations == 0
    assert elastic.applies(problem, result)


def test_an_infeasible_first_qp_goes_on_elastically_to_ipopts_optimum():
    pytest.importorskip("casadi")
    from reference_solvers import IpoptOCP

    problem = systems.van_der_pol()
    X, U = _from_zero_controls(problem)
    result = solve_sqp(problem, X, U)
    assert result.status is SQPStatus.CONVERGED and result.elastic_penalty is not None
    assert problem.state_bound_penalty is None  # the caller's problem is not modified
    assert problem.state_bound_violation(result.states).max() <= SQPOptions().tol_primal
    ref = IpoptOCP(problem, systems.casadi_dynamics(problem.name), tol=1e-10).solve(
        problem.x0, problem.x_ref, problem.u_ref, X, U)
    assert ref.success
    assert np.abs(result.controls - ref.controls).max() < 1e-5
    assert [h.iteration for h in result.history] == list(range(len(result.history)))


def test_no_feasible_point_near_is_a_status_with_the_violation():
    problem = systems.van_der_pol(x2_min=-0.25)  # IPOPT: Infeasible_Problem_Detected
    result = solve_sqp(problem, *_from_zero_controls(problem), SQPOptions(max_iterations=500))
    assert result.status is SQPStatus.QP_INFEASIBLE
    assert "no feasible point near" in result.message and result.elastic_penalty is not None
    assert result.iterations <= 500


def test_the_phases_share_the_iteration_budget():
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


def test_the_price_rises_while_each_raise_halves_the_violation():
    problem = systems.van_der_pol()
    X, U = _from_zero_controls(problem)
    failed = driver._solve(problem, X, U, SQPOptions())
    violations, prices = iter([1.0, 0.4, 0.0]), []

    def solve(prob, X_, U_, options, costate_guess=None, qp=None, working_set=None):
        # each penalized solve ends this far outside the bounds
        out = replace(failed, status=SQPStatus.CONVERGED, iterations=1, history=[], message="converged")
        if prob.state_bound_penalty is not None:
            prices.append(prob.state_bound_penalty)
            outside = next(violations)
            out = replace(out, states=np.where(np.arange(2) == 1, problem.x_min[:, 1:2] - outside, X_))
        return out

    result = elastic.recover(problem, failed, SQPOptions(), solve)
    assert np.allclose(np.array(prices) / prices[0], [1.0, elastic.RAISE, elastic.RAISE**2])
    assert result.status is SQPStatus.CONVERGED and result.iterations == 4  # three penalized, one hard
    stalled = iter([1.0, 0.6])
    violations = stalled
    prices.clear()
    assert elastic.recover(problem, failed, SQPOptions(), solve).status is SQPStatus.QP_INFEASIBLE
    assert len(prices) == 2
