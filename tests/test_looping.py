"""Acceptance tests of Part 1: the looping trajectory (and the Bonus altitude constraint)."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest
from course_model import DT, U_MAX, U_MIN, G, M, course_euler

from quadrotor_lib.course.looping import looping_initial_guess, looping_problem, looping_reference, solve_looping
from quadrotor_lib.course.metrics import loop_metrics
from quadrotor_lib.course.model import QuadrotorParams
from quadrotor_lib.course.simulator import wrap_angle

HAS_CASADI = importlib.util.find_spec("casadi") is not None

HORIZON = 250


@pytest.fixture(scope="module")
def loop(plan):
    return plan


@pytest.fixture(scope="module")
def bonus_loop(bonus_plan):
    return bonus_plan


def assert_is_a_loop(result):
    X, U = result.states, result.controls
    assert X.shape == (HORIZON + 1, 6) and U.shape == (HORIZON, 2)
    np.testing.assert_allclose(X[0], 0.0, rtol=0, atol=1e-12)  # x_0 = x0 is a QP equality: round-off only
    assert abs((X[-1, 4] - X[0, 4]) - 2 * math.pi) <= 0.05
    assert math.hypot(X[-1, 0] - X[0, 0], X[-1, 2] - X[0, 2]) <= 0.05
    assert U.min() >= U_MIN - 1e-6 and U.max() <= U_MAX + 1e-6
    residual = X[1:] - course_euler(X[:-1], U)
    assert np.abs(residual).max() <= 1e-6


# --------------------------------------------------------------------------- Part 1


def test_default_looping_is_a_converged_full_loop(loop):
    assert loop.converged, loop.message
    assert_is_a_loop(loop)


def test_default_looping_really_flies_a_loop(loop):
    X = loop.states
    # it goes up about two radii and comes back, turning monotonically overall
    assert X[:, 2].max() > 1.5
    assert np.all(np.diff(X[:, 4]) > -0.05)
    # upside down somewhere near the top of the circle
    top = np.argmax(X[:, 2])
    assert abs(X[top, 4] - math.pi) < 0.5
    # and the thrust stays positive while inverted (no "pulling" needed)
    assert loop.controls.sum(axis=1).min() > 0


def test_default_looping_ends_in_hover(loop):
    X, U = loop.states, loop.controls
    np.testing.assert_allclose(X[-1, [1, 3, 5]], 0.0, atol=0.05)
    np.testing.assert_allclose(U[-1], M * G / 2, atol=0.1)


def test_default_looping_cost_is_the_problem_objective(loop):
    problem = looping_problem()
    assert loop.cost == pytest.approx(problem.objective(loop.states, loop.controls), rel=1e-12)
    assert loop.primal_infeasibility <= 1e-8


# --------------------------------------------------------------------------- loop metrics


def test_loop_metrics_of_the_solution(loop):
    reference, _ = looping_reference(horizon=HORIZON)
    metrics = loop_metrics(loop.states, reference)
    assert metrics.completed and metrics.closes
    assert metrics.rotation == pytest.approx(2 * math.pi, abs=0.05)
    assert metrics.closure_error <= 0.05
    assert metrics.min_altitude == pytest.approx(loop.states[:, 2].min())
    assert 0 < metrics.rms_tracking_error <= metrics.max_tracking_error < 0.5
    assert math.isnan(loop_metrics(loop.states).max_tracking_error)


def test_loop_metrics_is_time_major_only(loop):
    # the course layout (6, T+1) is converted explicitly (Flight.from_course), never guessed
    with pytest.raises(ValueError, match="time-major"):
        loop_metrics(loop.states.T)


@pytest.mark.parametrize("shift", [0.0, 2 * math.pi, -4 * math.pi])
def test_loop_metrics_ignores_how_the_angle_is_wrapped(loop, shift):
    reference, _ = looping_reference(horizon=HORIZON)
    raw = loop_metrics(loop.states, reference)
    wrapped = loop_metrics(wrap_angle(loop.states), reference)
    shifted = loop.states.copy()
    shifted[:, 4] += shift
    assert wrapped.completed and wrapped.rotation == pytest.approx(raw.rotation, abs=1e-9)
    assert loop_metrics(shifted, reference).rotation == pytest.approx(raw.rotation, abs=1e-9)


def test_completed_and_settled_are_separate(loop):
    # a completed loop knocked off at the very end (as by the last push of a flight)
    # stays completed but is not settled; the figures say by how much
    assert loop_metrics(loop.states).settled
    knocked = loop.states.copy()
    knocked[-1, 4] -= 0.5
    knocked[-1, 0] += 0.4
    m = loop_metrics(knocked)
    assert m.completed and not m.settled
    assert m.final_attitude_error == pytest.approx(abs(loop.states[-1, 4] - loop.states[0, 4] - 0.5 - 2 * math.pi))
    assert m.max_rotation >= 2 * math.pi - 0.3 > m.rotation
    assert m.final_position_error > 0.3


def test_loop_metrics_detects_an_incomplete_loop(loop):
    # stop in the middle of the loop (it runs from t = 1 s to t = 3.5 s)
    half = loop.states[: round(2.25 / DT) + 1]
    metrics = loop_metrics(half)
    assert not metrics.completed and not metrics.settled
    assert metrics.max_rotation < 2 * math.pi - 0.3


@pytest.mark.parametrize("shape", [(HORIZON + 1,), (HORIZON + 1, 5), (5, HORIZON + 1), (2, HORIZON + 1, 6)])
def test_loop_metrics_rejects_bad_shapes(shape):
    with pytest.raises(ValueError, match="shape"):
        loop_metrics(np.zeros(shape))


def test_loop_metrics_rejects_nan(loop):
    states = loop.states.copy()
    states[10, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        loop_metrics(states)


# --------------------------------------------------------------------------- Bonus: p_y >= 0


def test_unconstrained_loop_dips_below_ground(loop):
    # the bonus constraint is active: without it the optimum goes about 3 cm below 0
    assert -0.1 < loop.states[:, 2].min() < -0.01


def test_altitude_constrained_loop(bonus_loop, loop):
    assert bonus_loop.converged, bonus_loop.message
    assert_is_a_loop(bonus_loop)
    assert bonus_loop.states[:, 2].min() >= -1e-6
    # the bound is active, so it costs something and has nonzero (lower-bound, negative) multipliers
    assert bonus_loop.cost > loop.cost
    mult = bonus_loop.state_bound_multipliers[:, 2]
    assert mult.min() < -1e-3 and mult.max() <= 1e-9
    np.testing.assert_array_equal(bonus_loop.state_bound_multipliers[:, [0, 1, 3, 4, 5]], 0.0)
    assert loop_metrics(bonus_loop.states).completed


def test_altitude_constrained_loop_problem_has_the_bound():
    problem = looping_problem(min_altitude=0.0)
    lo, hi = problem.state_bounds()
    np.testing.assert_array_equal(lo[:, 2], 0.0)
    assert np.all(np.isneginf(np.delete(lo, 2, axis=1))) and np.all(np.isposinf(hi))


# --------------------------------------------------------------------------- same optimum as IPOPT


@pytest.mark.skipif(not HAS_CASADI, reason="casadi not installed")
@pytest.mark.parametrize("min_altitude", [None, 0.0])
def test_same_optimum_as_ipopt(min_altitude, loop, bonus_loop):
    from reference_solvers import solve_ipopt  # benchmarks/ is on the tests' path (pyproject.toml)

    params = QuadrotorParams()
    problem = looping_problem(params, HORIZON, min_altitude=min_altitude)
    x_guess, u_guess = looping_initial_guess(problem, params)
    ipopt = solve_ipopt(problem, params, x_guess, u_guess)
    ours = loop if min_altitude is None else bonus_loop
    assert ipopt.success, ipopt.status
    np.testing.assert_allclose(ours.controls, ipopt.controls, atol=1e-4)
    assert ours.cost == pytest.approx(ipopt.cost, rel=1e-6)


# --------------------------------------------------------------------------- validation


def test_looping_problem_rejects_bad_horizon():
    with pytest.raises(ValueError, match="horizon"):
        looping_problem(horizon=0)
    with pytest.raises(ValueError, match="horizon"):
        looping_problem(horizon=-3)
    with pytest.raises(ValueError, match="horizon"):
        solve_looping(horizon=0)


@pytest.mark.parametrize("params", ["course", {"mass": 0.5}, 0.5])
def test_looping_problem_rejects_wrong_params_type(params):
    with pytest.raises(TypeError, match="QuadrotorParams"):
        looping_problem(params)


def test_looping_problem_rejects_nonfinite_min_altitude():
    with pytest.raises(ValueError, match="min_altitude"):
        looping_problem(min_altitude=float("nan"))


def test_looping_problem_shapes():
    problem = looping_problem(horizon=100)
    assert problem.horizon == 100 and (problem.nx, problem.nu) == (6, 2)
    assert problem.x_ref.shape == (101, 6) and problem.u_ref.shape == (100, 2)
    np.testing.assert_array_equal(problem.x0, np.zeros(6))
    np.testing.assert_allclose(problem.u_ref, M * G / 2)
    # the reference itself turns a full loop and ends back at the origin
    assert problem.x_ref[-1, 4] == pytest.approx(2 * math.pi)
    np.testing.assert_allclose(problem.x_ref[-1, [0, 2]], 0.0, atol=1e-12)


def test_initial_guess_is_dynamically_consistent():
    problem = looping_problem()
    x_guess, u_guess = looping_initial_guess(problem)
    assert x_guess.shape == (HORIZON + 1, 6) and u_guess.shape == (HORIZON, 2)
    assert u_guess.min() >= U_MIN and u_guess.max() <= U_MAX
    np.testing.assert_allclose(x_guess[0], 0.0, atol=1e-12)
    # exact Euler flight wherever the thrusts did not have to be clipped to [0, 10]
    residual = np.abs(x_guess[1:] - course_euler(x_guess[:-1], u_guess)).max(axis=1)
    clipped = np.any((u_guess <= U_MIN) | (u_guess >= U_MAX), axis=1)
    assert residual[~clipped].max() < 1e-9
    assert 0 < clipped.sum() < HORIZON // 5
    # and it already loops
    assert x_guess[-1, 4] == pytest.approx(2 * math.pi)


def test_min_altitude_above_the_start_is_rejected():
    with pytest.raises(ValueError, match="min_altitude"):
        looping_problem(min_altitude=0.1)
    with pytest.raises(TypeError, match="min_altitude"):
        looping_problem(min_altitude="a")
