"""Tests of the real-time MPC that flies the looping in the course simulator.

The Part-1 plans are solved once per module and passed as ``plan=`` so that no test
re-solves them. Closed-loop runs are 250 steps (10 s), disturbed runs use fixed seeds.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

import quadrotor_lib.solver.backend as sqp_module
from quadrotor_lib.looping import loop_metrics, looping_initial_guess, looping_problem
from quadrotor_lib.model import hover_thrust
from quadrotor_lib.mpc import MPCController, MPCStats
from quadrotor_lib.robustness import RunRecord, robustness_study, summarize
from quadrotor_lib.simulator import simulate
from quadrotor_lib.solver import solve_sqp

STEPS = 250
U_MIN, U_MAX = 0.0, 10.0
HOVER = hover_thrust()


@pytest.fixture(scope="module")
def plan():
    problem = looping_problem()
    result = solve_sqp(problem, *looping_initial_guess(problem))
    assert result.converged, result
    return result


@pytest.fixture(scope="module")
def plan0():
    problem = looping_problem(min_altitude=0.0)
    result = solve_sqp(problem, *looping_initial_guess(problem))
    assert result.converged, result
    return result


def run(ctrl: MPCController, steps: int = STEPS, disturbance: bool = False, seed: int | None = None):
    ctrl.reset()
    return simulate(np.zeros(6), ctrl, steps, disturbance=disturbance, seed=seed)


def assert_controls_ok(u: np.ndarray):
    assert np.all(np.isfinite(u))
    assert u.min() >= U_MIN - 1e-9, u.min()
    assert u.max() <= U_MAX + 1e-9, u.max()


def assert_stats_lengths(stats: MPCStats, n: int):
    for name in ("solve_time", "sqp_iterations", "qp_status", "failed", "cost", "max_slack"):
        assert len(getattr(stats, name)) == n, name


# --------------------------------------------------------------------------- undisturbed


def test_undisturbed_rti_reproduces_plan(plan):
    ctrl = MPCController(plan=plan)
    _, z, u = run(ctrl)
    ref = ctrl.reference_states[: STEPS + 1]
    np.testing.assert_array_equal(ref, plan.states)
    dev = np.hypot(z[0] - ref[:, 0], z[2] - ref[:, 2])
    assert dev.max() < 1e-3, dev.max()
    np.testing.assert_allclose(z.T, ref, atol=1e-3)
    np.testing.assert_allclose(u.T, plan.controls, atol=1e-2)
    m = loop_metrics(z, ref)
    assert m.completed, m
    assert m.rotation == pytest.approx(2 * np.pi, abs=0.3)
    assert_controls_ok(u)
    assert_stats_lengths(ctrl.stats, STEPS)
    assert ctrl.stats.failures == 0
    assert max(ctrl.stats.sqp_iterations) <= 1  # RTI: one QP at most per step


def test_reference_states_start_with_plan(plan):
    ctrl = MPCController(plan=plan)
    assert ctrl.plan_length == STEPS
    np.testing.assert_array_equal(ctrl.reference_states[: STEPS + 1], plan.states)
    np.testing.assert_array_equal(ctrl.reference_controls[:STEPS], plan.controls)


def test_plan_as_tuple_equivalent(plan):
    a = MPCController(plan=plan)
    b = MPCController(plan=(plan.states, plan.controls))
    np.testing.assert_array_equal(a.reference_states, b.reference_states)
    np.testing.assert_array_equal(a.reference_controls, b.reference_controls)
    np.testing.assert_array_equal(a(np.zeros(6), 0), b(np.zeros(6), 0))


# --------------------------------------------------------------------------- disturbed


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_disturbed_rti_completes_loop(plan, seed):
    ctrl = MPCController(plan=plan)
    _, z, u = run(ctrl, disturbance=True, seed=seed)
    assert np.all(np.isfinite(z))
    assert_controls_ok(u)
    m = loop_metrics(z, ctrl.reference_states[: STEPS + 1])
    assert m.completed, m
    assert_stats_lengths(ctrl.stats, STEPS)
    assert ctrl.stats.failures == 0
    # the pushes were real: the flight is not the plan
    assert m.max_tracking_error > 1e-3


def test_reset_makes_runs_reproducible(plan):
    ctrl = MPCController(plan=plan)
    _, za, ua = run(ctrl, steps=40, disturbance=True, seed=4)
    _, zb, ub = run(ctrl, steps=40, disturbance=True, seed=4)
    np.testing.assert_allclose(za, zb, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ua, ub, rtol=0, atol=1e-9)
    assert_stats_lengths(ctrl.stats, 40)  # reset cleared the statistics of the first run


def test_sqp_mode_short_disturbed_run(plan):
    ctrl = MPCController(plan=plan, mode="sqp")
    _, z, u = run(ctrl, steps=60, disturbance=True, seed=0)
    assert np.all(np.isfinite(z))
    assert_controls_ok(u)
    assert_stats_lengths(ctrl.stats, 60)
    assert ctrl.stats.failures == 0
    assert max(ctrl.stats.sqp_iterations) > 1
    assert ctrl.stats.summary()["mean_sqp_iterations"] > 1.0


# --------------------------------------------------------------------------- bonus: altitude


def test_min_altitude_undisturbed(plan0):
    ctrl = MPCController(min_altitude=0.0, plan=plan0)
    _, z, u = run(ctrl)
    assert z[2].min() >= -1e-6, z[2].min()
    m = loop_metrics(z, ctrl.reference_states[: STEPS + 1])
    assert m.completed, m
    assert_controls_ok(u)
    assert ctrl.stats.failures == 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_min_altitude_disturbed(plan0, seed):
    ctrl = MPCController(min_altitude=0.0, plan=plan0)
    _, z, u = run(ctrl, disturbance=True, seed=seed)
    assert z[2].min() >= -0.05, z[2].min()
    m = loop_metrics(z, ctrl.reference_states[: STEPS + 1])
    assert m.completed, m
    assert_controls_ok(u)
    assert ctrl.stats.failures == 0
    assert all(np.isfinite(ctrl.stats.max_slack))


# --------------------------------------------------------------------------- fault injection


class FlakyQP:
    """Wraps ``qpsolvers.solve_problem``; every ``every``-th call fails in the chosen way."""

    def __init__(self, real, every: int, how: str):
        self.real, self.every, self.how = real, every, how
        self.calls = 0
        self.injected = 0

    def __call__(self, problem, *args, **kwargs):
        self.calls += 1
        if self.every and self.calls % self.every == 0:
            self.injected += 1
            if self.how == "raise":
                raise qpsolvers.SolverError("injected QP failure")
            return qpsolvers.Solution(problem, found=False)
        return self.real(problem, *args, **kwargs)


@pytest.mark.parametrize("how", ["raise", "not_found"])
def test_flaky_qp_backend(plan, monkeypatch, how):
    flaky = FlakyQP(qpsolvers.solve_problem, every=7, how=how)
    monkeypatch.setattr(sqp_module.qpsolvers, "solve_problem", flaky)
    ctrl = MPCController(plan=plan)
    _, z, u = run(ctrl, disturbance=True, seed=0)
    assert flaky.calls >= STEPS - 1 and flaky.injected > 0
    assert np.all(np.isfinite(z))
    assert_controls_ok(u)
    assert_stats_lengths(ctrl.stats, STEPS)
    assert 0 < ctrl.stats.failures <= flaky.injected
    m = loop_metrics(z, ctrl.reference_states[: STEPS + 1])
    assert m.completed, m
    if how == "raise":
        failed = [s for s, f in zip(ctrl.stats.qp_status, ctrl.stats.failed, strict=True) if f]
        assert all("SolverError" in s for s in failed), failed


def _always_fail(*args, **kwargs):
    raise qpsolvers.SolverError("QP backend down")


# off the plan, so that the SQP cannot stop at its initial point (from rest at step 0
# the plan is already optimal and no QP is solved at all)
Z_OFF = np.array([0.05, 0.1, -0.05, 0.2, 0.05, -0.1])


def test_always_failing_qp_hover_fallback(plan, monkeypatch):
    monkeypatch.setattr(sqp_module.qpsolvers, "solve_problem", _always_fail)
    ctrl = MPCController(plan=plan)
    z = Z_OFF
    u0 = ctrl(z, 0)
    np.testing.assert_allclose(u0, [HOVER, HOVER])  # no previous plan: hover
    for i in range(1, 6):
        u = ctrl(z, i)
        assert u.shape == (2,)
        assert np.all(np.isfinite(u))
        assert np.all(u >= U_MIN) and np.all(u <= U_MAX)
    assert ctrl.stats.failures == 6
    assert_stats_lengths(ctrl.stats, 6)


def test_always_failing_qp_in_simulator(plan, monkeypatch):
    monkeypatch.setattr(sqp_module.qpsolvers, "solve_problem", _always_fail)
    ctrl = MPCController(plan=plan, mode="sqp")
    _, z, u = simulate(Z_OFF, ctrl, 20, disturbance=True, seed=1)
    assert np.all(np.isfinite(z))
    assert_controls_ok(u)
    assert ctrl.stats.failures == 20


def test_fallback_applies_shifted_previous_plan(plan, monkeypatch):
    ctrl = MPCController(plan=plan)
    z = Z_OFF
    ctrl(z, 0)
    assert ctrl.stats.failures == 0
    expected = np.clip(ctrl.last_result.controls[1], U_MIN, U_MAX)
    monkeypatch.setattr(sqp_module.qpsolvers, "solve_problem", _always_fail)
    u1 = ctrl(z, 1)
    assert ctrl.stats.failures == 1
    np.testing.assert_allclose(u1, expected, rtol=0, atol=1e-12)


def test_recovers_after_qp_outage(plan, monkeypatch):
    flaky = FlakyQP(qpsolvers.solve_problem, every=1, how="raise")  # every call fails
    monkeypatch.setattr(sqp_module.qpsolvers, "solve_problem", flaky)
    ctrl = MPCController(plan=plan)
    z = Z_OFF
    for i in range(3):
        ctrl(z, i)
    flaky.every = 0  # backend back
    u = ctrl(z, 3)
    assert ctrl.stats.failed == [True, True, True, False]
    assert_controls_ok(u[:, None])


# --------------------------------------------------------------------------- bad input


@pytest.fixture(scope="module")
def ctrl(plan):
    return MPCController(plan=plan)


@pytest.mark.parametrize(
    "z, i",
    [
        (np.zeros(5), 0),
        (np.zeros(7), 0),
        (np.zeros((6, 1)), 0),
        (np.full(6, np.nan), 0),
        (np.array([0, 0, np.inf, 0, 0, 0.0]), 0),
        (np.zeros(6), -1),
        (np.zeros(6), 1.5),
        (np.zeros(6), True),
    ],
)
def test_controller_bad_input(ctrl, z, i):
    with pytest.raises(ValueError):
        ctrl(z, i)


def test_bad_input_does_not_touch_stats(ctrl):
    ctrl.reset()
    with pytest.raises(ValueError):
        ctrl(np.zeros(5), 0)
    assert_stats_lengths(ctrl.stats, 0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"horizon": 0},
        {"horizon": -3},
        {"horizon": 2.5},
        {"mode": "foo"},
        {"mode": "RTI"},
        {"slack_penalty": 0.0},
        {"slack_penalty": np.nan},
    ],
)
def test_constructor_bad_arguments(plan, kwargs):
    with pytest.raises(ValueError):
        MPCController(plan=plan, **kwargs)


def test_constructor_bad_plan(plan):
    with pytest.raises(ValueError):
        MPCController(plan=(plan.states[:, :5], plan.controls))
    with pytest.raises(ValueError):
        MPCController(plan=(plan.states, plan.controls[:-1]))


# --------------------------------------------------------------------------- reference window


def test_reference_window_shapes_and_start(plan):
    ctrl = MPCController(plan=plan, horizon=30)
    xs, us = ctrl.reference_window(0)
    assert xs.shape == (31, 6) and us.shape == (30, 2)
    np.testing.assert_array_equal(xs, plan.states[:31])
    np.testing.assert_array_equal(us, plan.controls[:30])
    xs, us = ctrl.reference_window(100)
    np.testing.assert_array_equal(xs, plan.states[100:131])
    np.testing.assert_array_equal(us, plan.controls[100:130])


@pytest.mark.parametrize("i", [STEPS, STEPS + 5, STEPS + 40, 10_000])
def test_reference_window_past_end_holds_hover(plan, i):
    ctrl = MPCController(plan=plan, horizon=30)
    xs, us = ctrl.reference_window(i)
    assert xs.shape == (31, 6) and us.shape == (30, 2)
    tail = xs[1:] if i == STEPS else xs  # at i = T the first knot is the plan's last state
    np.testing.assert_array_equal(tail[:, [1, 3, 5]], 0.0)
    np.testing.assert_array_equal(tail, np.repeat(tail[:1], len(tail), axis=0))
    np.testing.assert_allclose(tail[0, [0, 2, 4]], plan.states[-1, [0, 2, 4]])
    np.testing.assert_allclose(us, HOVER)


def test_reference_window_straddling_end(plan):
    ctrl = MPCController(plan=plan, horizon=30)
    xs, us = ctrl.reference_window(STEPS - 10)
    np.testing.assert_array_equal(xs[:11], plan.states[STEPS - 10 :])
    np.testing.assert_array_equal(us[:10], plan.controls[STEPS - 10 :])
    np.testing.assert_allclose(us[10:], HOVER)
    np.testing.assert_array_equal(xs[11:, [1, 3, 5]], 0.0)


def test_controller_past_plan_end_hovers(plan):
    ctrl = MPCController(plan=plan)
    xs, _ = ctrl.reference_window(10_000)
    u = ctrl(xs[0].copy(), 10_000)
    np.testing.assert_allclose(u, [HOVER, HOVER], atol=1e-5)


def test_flight_longer_than_plan_holds_hover(plan):
    # 11 s with a 10 s plan: after the loop the reference is the final hover
    ctrl = MPCController(plan=plan)
    _, z, u = run(ctrl, steps=STEPS + 25)
    assert_controls_ok(u)
    np.testing.assert_allclose(z[[0, 2, 4], STEPS:].T, np.repeat(plan.states[-1:, [0, 2, 4]], 26, axis=0), atol=1e-3)
    np.testing.assert_allclose(z[[1, 3, 5], -1], 0.0, atol=1e-3)
    np.testing.assert_allclose(u[:, -1], [HOVER, HOVER], atol=1e-3)


# --------------------------------------------------------------------------- robustness study


def test_robustness_study_two_seeds(plan):
    records = robustness_study(seeds=[0, 1], processes=1, plan=plan)
    assert len(records) == 2
    assert all(isinstance(r, RunRecord) for r in records)
    assert [r.seed for r in records] == [0, 1]
    for r in records:
        assert r.completed, r
        assert r.finite
        assert r.qp_failures == 0
        assert U_MIN - 1e-9 <= r.u_min <= r.u_max <= U_MAX + 1e-9
    assert records[0].max_tracking_error != records[1].max_tracking_error  # different pushes
    s = summarize(records)
    assert s["runs"] == 2
    assert s["completion_rate"] == 1.0
    assert s["all_finite"] is True
    assert s["qp_failures"] == 0


def test_summarize_empty_raises():
    with pytest.raises(ValueError):
        summarize([])


def test_robustness_study_no_seeds_raises(plan):
    with pytest.raises(ValueError):
        robustness_study(seeds=[], processes=1, plan=plan)


def test_second_run_without_reset_cold_starts(plan):
    # a new run (time index back to 0) must not warm-start from the previous run's end
    ctrl = MPCController(plan=plan)
    _, z1, u1 = simulate(np.zeros(6), ctrl, 60, disturbance=True, seed=3)
    _, z2, u2 = simulate(np.zeros(6), ctrl, 60, disturbance=True, seed=3)
    np.testing.assert_allclose(u2, u1, atol=1e-9)


def test_run_disturbed_uses_the_controllers_params():
    from quadrotor_lib.looping import solve_looping
    from quadrotor_lib.model import QuadrotorParams
    from quadrotor_lib.robustness import run_disturbed

    heavy = QuadrotorParams(mass=0.6)
    plan = solve_looping(heavy)
    ctrl = MPCController(params=heavy, plan=plan)
    record, (_, z, _), _ = run_disturbed(0, duration=2.0, disturbance=False, controller=ctrl)
    # simulated with the controller's (heavier) model, the MPC reproduces its own plan exactly
    assert record.max_tracking_error < 1e-6
    np.testing.assert_allclose(z.T, plan.states[: z.shape[1]], atol=1e-6)


def test_bad_option_types_are_named(plan):
    with pytest.raises(TypeError, match="sqp_options"):
        MPCController(plan=plan, sqp_options={"max_iterations": 3})
    with pytest.raises(TypeError, match="weights"):
        MPCController(plan=plan, weights={"q": 1})
    with pytest.raises(ValueError, match="plan"):
        MPCController(plan=(plan.states, plan.controls, None))
