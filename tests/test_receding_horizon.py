"""The receding-horizon core (quadrotor_lib.engine.receding_horizon) on a system that is not the quadrotor."""

from __future__ import annotations

import numpy as np
import pytest
from solver_systems import benchmark_systems as systems

from quadrotor_lib.engine.receding_horizon import RecedingHorizon
from quadrotor_lib.engine.solver import SQPOptions, solve_sqp
from quadrotor_lib.engine.solver.qp.faults import random_qp_failures

HORIZON, STEPS, PERIOD = 30, 160, 25


@pytest.fixture(scope="module")
def swing_up():
    """The cart-pole swing-up plan (N = 80, Jacobians only), then held upright at rest."""
    problem = systems.cartpole(jacobians_only=True)
    U0 = np.zeros((problem.horizon, 1))
    plan = solve_sqp(problem, problem.rollout(U0), U0, SQPOptions(max_iterations=500))
    assert plan.converged
    upright = np.array([0.0, np.pi, 0.0, 0.0])
    xs = np.vstack([plan.states, np.tile(upright, (STEPS + HORIZON + 1, 1))])
    us = np.vstack([plan.controls, np.zeros((STEPS + HORIZON + 1, 1))])
    return xs, us


def _controller(xs):
    tracking = systems.cartpole(jacobians_only=True, horizon=HORIZON, x0=xs[0], x_ref=xs[: HORIZON + 1],
                                u_ref=np.zeros((HORIZON, 1)), Q_terminal=np.diag([100.0, 100.0, 10.0, 10.0]))
    rti = SQPOptions(hessian="gauss-newton", max_iterations=1, line_search=False, final_kkt_measures=False)
    return RecedingHorizon({"tracking": tracking}, rti, default_control=np.zeros(1))


def _fly(controller, xs, us, seed):
    """Closed loop on the Euler model with a random push on (v, omega) every PERIOD steps."""
    rng = np.random.default_rng(seed)
    x, states, controls = xs[0].copy(), [xs[0].copy()], []
    for i in range(STEPS):
        u = controller.step(x, i, xs[i : i + HORIZON + 1], us[i : i + HORIZON])
        controls.append(u)
        x = systems.cartpole_dynamics(x[None], u[None])[0]
        if i % PERIOD == PERIOD - 1:
            x[2:] += rng.uniform(-1.0, 1.0, 2) * [0.3, 1.0]  # m/s on the cart, rad/s on the pole
        states.append(x.copy())
    return np.array(states), np.array(controls)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_core_flies_the_cart_pole_swing_up_through_pushes(swing_up, seed):
    xs, us = swing_up
    controller = _controller(xs)
    states, controls = _fly(controller, xs, us, seed)
    assert np.all(np.isfinite(states)) and np.all(np.abs(controls) <= systems.CP_FMAX + 1e-12)
    assert controller.stats.failures == 0 and len(controller.stats.solve_time) == STEPS
    # swung up and kept upright through the pushes (each turns the pole by up to 0.2 rad), the cart on its track
    upright = np.abs(states[:, 1] - np.pi)
    assert upright[90:].max() < 0.5
    assert upright[[124, 149]].max() < 0.05  # recovered from each push before the next one
    assert np.abs(states[:, 0]).max() < systems.CP_PMAX + 0.05


def test_the_core_falls_back_on_the_shifted_plan_and_stays_in_bounds(swing_up):
    xs, us = swing_up
    controller = _controller(xs)
    with random_qp_failures(0.2, seed=7):
        states, controls = _fly(controller, xs, us, 3)
    assert controller.stats.failures > 10
    assert np.all(np.isfinite(controls)) and np.all(np.abs(controls) <= systems.CP_FMAX + 1e-12)
    assert np.abs(states[90:, 1] - np.pi).max() < 0.5


def test_the_core_checks_its_arguments(swing_up):
    xs, _ = swing_up
    problem = systems.cartpole(jacobians_only=True, horizon=HORIZON)
    rti = SQPOptions(hessian="gauss-newton", max_iterations=1, line_search=False)
    with pytest.raises(ValueError, match="bound layout"):
        RecedingHorizon({"a": problem, "b": systems.cartpole(jacobians_only=True, horizon=HORIZON // 2)}, rti,
                        default_control=np.zeros(1))
    with pytest.raises(ValueError, match="default_control"):
        RecedingHorizon({"a": problem}, rti, default_control=0.0)
    with pytest.raises(TypeError, match="mapping"):
        RecedingHorizon([problem], rti, default_control=np.zeros(1))
    with pytest.raises(TypeError, match="options"):
        RecedingHorizon({"a": problem}, {"hessian": "gauss-newton"}, default_control=np.zeros(1))


def test_the_parts_of_a_step_add_up_to_the_step(swing_up):
    import time

    from quadrotor_lib.engine.receding_horizon import TIME_PARTS

    xs, us = swing_up
    controller = _controller(xs)
    walls = []
    for i in range(5):
        started = time.perf_counter()
        time.sleep(0.002)  # the caller's work between the measurement and the step
        controller.step(xs[i], i, xs[i: i + HORIZON + 1], us[i: i + HORIZON], started=started)
        walls.append(time.perf_counter() - started)
    stats = controller.stats
    # the parts cover the call: the step's time is its wall time from the measurement, less only the record
    assert all(0.9 * w <= t <= w for t, w in zip(stats.solve_time, walls, strict=True))
    parts = stats.time_breakdown()
    assert list(parts) == list(TIME_PARTS) and all(v >= 0.0 for k, v in parts.items() if k != "sqp_other")
    assert sum(parts.values()) == pytest.approx(np.mean(stats.solve_time), rel=1e-9)
    assert parts["controller"] >= 0.002  # counted from the caller's measurement, not from the call
    for s in stats.steps:
        assert s.solve_time == pytest.approx(s.controller_time + s.warm_start_time + s.update_time + s.sqp_time
                                             + s.bookkeeping_time, rel=1e-12)
        assert s.preparation_time + s.feedback_time <= s.sqp_time
