"""Tests of the real-time MPC that flies the looping in the course simulator.

The Part-1 plans are solved once per module and passed as ``plan`` so that no test
re-solves them. Closed-loop runs are 250 steps (10 s), disturbed runs use fixed seeds.
Arrays are time-major (``fly``); ``simulate`` is used where the course call matters.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

from quadrotor_lib.course.disturbance import ForcedPushRng, PushModel
from quadrotor_lib.course.looping import solve_looping
from quadrotor_lib.course.metrics import loop_metrics
from quadrotor_lib.course.model import QuadrotorParams, hover_thrust, next_state
from quadrotor_lib.course.mpc import MPCController, MPCStats, MPCWeights, RecoveryMode
from quadrotor_lib.course.mpc_settings import MPC_ACTIVE_SET_ITERATIONS
from quadrotor_lib.course.robustness import RunSpec, run_one
from quadrotor_lib.course.simulator import WrappedAngle, fly, simulate
from quadrotor_lib.course.tightening import altitude_backoff, altitude_guard, recovery_headroom, recovery_thrust
from quadrotor_lib.engine.solver import SQPOptions
from quadrotor_lib.engine.solver.qp.active_set import ActiveSetSolver
from quadrotor_lib.engine.solver.qp.faults import random_qp_failures, with_faults

STEPS = 250
U_MIN, U_MAX = 0.0, 10.0
HOVER = hover_thrust()
# every QP to the backend, for the tests that make the backend itself fail (the active-set
# path would otherwise solve most QPs without calling it)
BACKEND_ONLY = SQPOptions(hessian="gauss-newton", max_iterations=20, qp_solver="clarabel")


def run(ctrl: MPCController, steps: int = STEPS, disturbance: bool = False, seed: int | None = None, law=None):
    """Reset ``ctrl`` and fly it from the origin; returns t, z (T+1, 6), u (T, 2)."""
    ctrl.reset()
    flight = fly(np.zeros(6), law or ctrl, steps, pushes=PushModel.course() if disturbance else None, seed=seed)
    return flight.t, flight.states, flight.controls


def assert_controls_ok(u: np.ndarray):
    assert np.all(np.isfinite(u))
    assert u.min() >= U_MIN - 1e-9, u.min()
    assert u.max() <= U_MAX + 1e-9, u.max()


def assert_stats_lengths(stats: MPCStats, n: int):
    for name in ("solve_time", "sqp_iterations", "qp_status", "failed", "cost", "max_slack", "qp_rows"):
        assert len(getattr(stats, name)) == n, name


# --------------------------------------------------------------------------- undisturbed


def test_undisturbed_rti_reproduces_plan(plan):
    ctrl = MPCController(plan=plan)
    _, z, u = run(ctrl)
    ref = ctrl.reference_states[: STEPS + 1]
    np.testing.assert_array_equal(ref, plan.states)
    dev = np.hypot(z[:, 0] - ref[:, 0], z[:, 2] - ref[:, 2])
    assert dev.max() < 1e-3, dev.max()
    np.testing.assert_allclose(z, ref, atol=1e-3)
    np.testing.assert_allclose(u, plan.controls, atol=1e-2)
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
    # without the default time budget, so that the run does not depend on the machine's load
    ctrl = MPCController(plan=plan, mode="sqp", sqp_options=SQPOptions(hessian="gauss-newton", max_iterations=20))
    _, z, u = run(ctrl, steps=60, disturbance=True, seed=0)
    assert np.all(np.isfinite(z))
    assert_controls_ok(u)
    assert_stats_lengths(ctrl.stats, 60)
    assert ctrl.stats.failures == 0
    assert max(ctrl.stats.sqp_iterations) > 1
    assert ctrl.stats.summary()["mean_sqp_iterations"] > 1.0


# --------------------------------------------------------------------------- bonus: altitude


def test_min_altitude_undisturbed(bonus_plan):
    ctrl = MPCController(min_altitude=0.0, plan=bonus_plan)
    _, z, u = run(ctrl)
    assert z[:, 2].min() >= -1e-6, z[:, 2].min()
    m = loop_metrics(z, ctrl.reference_states[: STEPS + 1])
    assert m.completed, m
    assert_controls_ok(u)
    assert ctrl.stats.failures == 0


@pytest.mark.parametrize("seed", [0, 1, 2, 1001])
def test_robust_min_altitude_disturbed(bonus_plan, seed):
    # the tightened bound keeps p_y >= 0 at every step under the course pushes
    ctrl = MPCController(bonus_plan, min_altitude=0.0)
    _, z, u = run(ctrl, disturbance=True, seed=seed)
    assert z[:, 2].min() >= -1e-6, z[:, 2].min()
    m = loop_metrics(z, ctrl.reference_states[: STEPS + 1])
    assert m.completed, m
    assert_controls_ok(u)
    assert ctrl.stats.failures == 0
    assert all(np.isfinite(ctrl.stats.max_slack))
    assert max(ctrl.stats.qp_rows) > 0  # the altitude rows enter the QPs


def test_bonus_steps_after_a_push_settle_in_the_active_set(bonus_plan):
    # the step after a push is the Bonus's longest: its QP settles in the active set within the MPC's budget
    # (with the engine's 8 solves it went on to the interior-point method and its polish, about 25 solves)
    ctrl = MPCController(bonus_plan, min_altitude=0.0)
    run(ctrl, disturbance=True, seed=11)
    kkt = np.array(ctrl.stats.kkt_solves)
    assert np.percentile(kkt, 99) <= MPC_ACTIVE_SET_ITERATIONS, np.sort(kkt)[-5:]
    assert sum(ctrl.stats.backend_solves) == 0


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
    monkeypatch.setattr(qpsolvers, "solve_problem", flaky)
    ctrl = MPCController(plan=plan, sqp_options=BACKEND_ONLY)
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
        assert all("injected" in s for s in failed), failed


def _always_fail(*args, **kwargs):
    raise qpsolvers.SolverError("QP backend down")


# off the plan, so that the SQP cannot stop at its initial point (from rest at step 0
# the plan is already optimal and no QP is solved at all)
Z_OFF = np.array([0.05, 0.1, -0.05, 0.2, 0.05, -0.1])


def test_always_failing_qp_hover_fallback(plan, monkeypatch):
    monkeypatch.setattr(qpsolvers, "solve_problem", _always_fail)
    ctrl = MPCController(plan=plan, sqp_options=BACKEND_ONLY)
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
    monkeypatch.setattr(qpsolvers, "solve_problem", _always_fail)
    ctrl = MPCController(plan=plan, mode="sqp", sqp_options=BACKEND_ONLY)
    _, z, u = simulate(Z_OFF, ctrl, 20, disturbance=True, seed=1)  # the course call and layout
    assert z.shape == (6, 21) and u.shape == (2, 20)
    assert np.all(np.isfinite(z))
    assert_controls_ok(u)
    assert ctrl.stats.failures == 20


def test_fallback_applies_shifted_previous_plan(plan, monkeypatch):
    ctrl = MPCController(plan=plan, sqp_options=BACKEND_ONLY)
    z = Z_OFF
    ctrl(z, 0)
    assert ctrl.stats.failures == 0
    expected = np.clip(ctrl.last_result.controls[1], U_MIN, U_MAX)
    monkeypatch.setattr(qpsolvers, "solve_problem", _always_fail)
    u1 = ctrl(z, 1)
    assert ctrl.stats.failures == 1
    np.testing.assert_allclose(u1, expected, rtol=0, atol=1e-12)


def test_recovers_after_qp_outage(plan, monkeypatch):
    flaky = FlakyQP(qpsolvers.solve_problem, every=1, how="raise")  # every call fails
    monkeypatch.setattr(qpsolvers, "solve_problem", flaky)
    ctrl = MPCController(plan=plan, sqp_options=BACKEND_ONLY)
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
    np.testing.assert_allclose(z[STEPS:, [0, 2, 4]], np.repeat(plan.states[-1:, [0, 2, 4]], 26, axis=0), atol=1e-3)
    np.testing.assert_allclose(z[-1, [1, 3, 5]], 0.0, atol=1e-3)
    np.testing.assert_allclose(u[-1], [HOVER, HOVER], atol=1e-3)


def test_second_run_without_reset_cold_starts(plan):
    # a new run (time index back to 0) must not warm-start from the previous run's end
    ctrl = MPCController(plan=plan)
    _, z1, u1 = simulate(np.zeros(6), ctrl, 60, disturbance=True, seed=3)
    _, z2, u2 = simulate(np.zeros(6), ctrl, 60, disturbance=True, seed=3)
    np.testing.assert_allclose(u2, u1, atol=1e-9)


def test_bad_option_types_are_named(plan):
    with pytest.raises(TypeError, match="sqp_options"):
        MPCController(plan=plan, sqp_options={"max_iterations": 3})
    with pytest.raises(TypeError, match="weights"):
        MPCController(plan=plan, weights={"q": 1})
    with pytest.raises(TypeError, match="plan"):
        MPCController(plan=(plan.states, plan.controls, None))
    with pytest.raises(TypeError, match="pushes"):
        MPCController(plan, pushes=(1, 1, 1))
    with pytest.raises(ValueError, match="constraint_horizon"):
        MPCController(plan, min_altitude=0.0, constraint_horizon=0)


# --------------------------------------------------------------------------- angle invariance


def _shifted(controller, shift: float):
    return lambda z, i: controller(z + np.array([0, 0, 0, 0, shift, 0]), i)


@pytest.mark.parametrize("seed", [3, 11])
def test_wrapped_and_shifted_angles_fly_the_same_closed_loop(plan, seed):
    ctrl = MPCController(plan)
    _, z_raw, u_raw = run(ctrl, disturbance=True, seed=seed)
    _, z_wrap, u_wrap = run(ctrl, disturbance=True, seed=seed, law=WrappedAngle(ctrl))
    _, z_shift, u_shift = run(ctrl, disturbance=True, seed=seed, law=_shifted(ctrl, -4 * np.pi))
    np.testing.assert_allclose(u_wrap, u_raw, rtol=0, atol=1e-6)
    np.testing.assert_allclose(u_shift, u_raw, rtol=0, atol=1e-6)
    np.testing.assert_allclose(z_wrap, z_raw, rtol=0, atol=1e-6)
    assert loop_metrics(z_wrap, ctrl.reference_states[: STEPS + 1]).completed


@pytest.mark.parametrize("i", [0, 60, 100, 300])
def test_same_thrusts_for_every_branch_of_the_measured_angle(plan, i):
    ctrl = MPCController(plan)
    z = ctrl.reference_window(i)[0][0] + np.array([0.05, -0.1, 0.03, 0.2, 0.1, -0.3])
    thrusts = []
    for n in (-2, -1, 0, 1, 3):
        ctrl.reset()
        thrusts.append(ctrl(z + np.array([0, 0, 0, 0, 2 * np.pi * n, 0]), i))
    np.testing.assert_allclose(np.array(thrusts), np.repeat(thrusts[2][None], 5, axis=0), rtol=0, atol=1e-6)


def test_hover_at_the_origin_past_the_plan_end_gives_hover_thrust(plan):
    # the final reference angle is 2 pi; the measured 0 is the same attitude
    ctrl = MPCController(plan)
    np.testing.assert_allclose(ctrl(np.zeros(6), 300), [HOVER, HOVER], atol=1e-5)
    final = ctrl.reference_window(300)[0][0]
    for n in (0, -1):  # at the final hover itself, on either branch: exactly hover
        ctrl.reset()
        np.testing.assert_allclose(ctrl(final + np.array([0, 0, 0, 0, 2 * np.pi * n, 0]), 300), [HOVER, HOVER],
                                   atol=1e-5)
    ctrl.reset()  # at the start, on the plan: the plan's first control
    np.testing.assert_allclose(ctrl(np.zeros(6), 0), plan.controls[0], atol=1e-6)


def test_lift_angle_picks_the_nearest_branch():
    assert MPCController.lift_angle(0.1, 2 * np.pi) == pytest.approx(2 * np.pi + 0.1)
    assert MPCController.lift_angle(-3.0, 3.5) == pytest.approx(-3.0 + 2 * np.pi)
    assert MPCController.lift_angle(1.0, 1.2) == 1.0


# --------------------------------------------------------------------------- robust altitude bound


def test_backoff_for_the_course_pushes_is_one_step_of_the_push():
    b = altitude_backoff(PushModel.course(), steps=10)
    assert b[0] == 0.0
    # a_r = 2 * 10 / 0.5 - 9.81 = 30.19 m/s^2 cancels a 1 m/s push in one step of 0.04 s
    np.testing.assert_allclose(b[1:], 0.04 * 1.0, rtol=1e-12)


def test_backoff_for_larger_pushes_includes_the_recovery():
    b = altitude_backoff(PushModel.course(scale=2.0), steps=10)
    a_r = 2 * 10 / 0.5 - 9.81
    # velocity error 2, then 2 - 0.04 a_r, then 0
    np.testing.assert_allclose(b[1:4], [0.08, 0.08 + 0.04 * (2 - 0.04 * a_r), 0.08 + 0.04 * (2 - 0.04 * a_r)])
    assert np.all(np.diff(b) >= 0)
    np.testing.assert_array_equal(altitude_backoff(PushModel(bound=(0, 0, 0))), 0.0)


def test_altitude_bound_follows_the_push_schedule(bonus_plan):
    ctrl = MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel.course())
    b = ctrl.backoff
    assert b[1] == pytest.approx(0.04) and np.all(np.diff(b) >= 0)  # dt * w, then the recovery ramp
    # at step 0 the push after step 0 hits knot 1: knots 2.. are tightened, b(k - 1)
    b0 = ctrl.altitude_bound(0)
    np.testing.assert_allclose(b0[:2], 0.0)
    np.testing.assert_allclose(b0[2:], b[1:50])
    # at step 5 the next push is after step 25: it hits knot 21, knots 22.. are tightened
    b5 = ctrl.altitude_bound(5)
    np.testing.assert_allclose(b5[:22], 0.0)
    np.testing.assert_allclose(b5[22:], b[1:30])
    # nominal: a zero push bound gives the plain bound everywhere
    nominal = MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel(bound=(0, 0, 0)))
    np.testing.assert_allclose(nominal.altitude_bound(0), 0.0)
    # unknown schedule: every knot that a push can reach
    anytime = MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel(period=None))
    np.testing.assert_allclose(anytime.altitude_bound(7)[2:], anytime.backoff[1:50])
    short = MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel.course(), constraint_horizon=10)
    assert np.all(np.isneginf(short.altitude_bound(0)[11:]))


def test_unknown_push_instants_tighten_from_the_first_knot_at_every_step(bonus_plan):
    """known_instants=False: one push per period at a phase the controller does not know; the ramp starts at
    knot 2 (the first a push can move) at every step, the same back-off as the schedule's (the recovery is
    the same), and the fallback's guard expects the push at every step."""
    unknown = MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel.course(known_instants=False))
    known = MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel.course())
    assert MPCController(bonus_plan, min_altitude=0.0).pushes == unknown.pushes  # the default
    np.testing.assert_array_equal(unknown.backoff, known.backoff)
    for i in (0, 5, 12, 24, 130):
        np.testing.assert_allclose(unknown.altitude_bound(i)[2:], unknown.backoff[1:50])
        np.testing.assert_allclose(unknown.altitude_bound(i)[:2], 0.0)
    assert unknown.pushes.may_push(np.arange(30)).all() and unknown.pushes.is_push_step(np.arange(30)).sum() == 2
    with pytest.raises(TypeError, match="known_instants"):
        PushModel(known_instants="no")


def test_unknown_instants_cover_a_push_at_every_phase_and_every_knot(bonus_plan):
    """At every step of a push period, the unknown-instant bound is at least the course-schedule ramp of a push
    hitting any knot j >= 1 first (b non-decreasing): whatever the phase, the knots are tightened as if the
    controller knew it."""
    unknown = MPCController(bonus_plan, min_altitude=0.0)  # the default: instants unknown
    b, N = unknown.backoff, unknown.horizon
    k = np.arange(N + 1)
    for i in range(unknown.pushes.period):
        bound = unknown.altitude_bound(i)
        for j in range(1, N + 1):
            np.testing.assert_array_less(b[np.clip(k - j, 0, N)] - 1e-15, bound)
    # the course-schedule controller does not: between its pushes the knots before the next one are not tightened
    known = MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel.course())
    assert np.any(known.altitude_bound(5)[2:22] < b[1:21])


def test_pushes_off_the_schedule_keep_the_ground_only_with_unknown_instants(bonus_plan):
    """Pushes after steps 12, 37, 62, ...: the course-schedule controller tightens the wrong knots and goes below
    the ground on some of four seeds; the unknown-instant one stays above it (to the QP tolerance) on all and
    completes the loop."""
    shifted, lows = PushModel(first_step=12), []
    for seed in range(4):
        schedule = MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel.course())
        lows.append(fly(np.zeros(6), schedule, STEPS, pushes=shifted, seed=seed).states[:, 2].min())
        unknown = MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel(first_step=12, known_instants=False))
        flight = fly(np.zeros(6), unknown, STEPS, pushes=shifted, seed=seed)
        assert flight.states[:, 2].min() >= -1e-6
        assert loop_metrics(flight.states, unknown.reference_states[: STEPS + 1]).completed
    assert min(lows) < -1e-3


def test_a_flight_thrown_off_the_plan_near_the_ground_turns_upright_first(bonus_plan):
    """Pushes after steps 15, 40, 65, ... with the corner (+1, -1, +1) on the third (at the loop exit, descending):
    the flight is thrown far off the plan near the ground. With the recovery mode's tracking scale it swings
    there, tilted beyond the plan's attitude that the back-off assumes, and goes below the ground; with its
    bounded scale (the default with the altitude bound) it turns upright first and stays above it."""
    def lowest(mode: RecoveryMode) -> float:
        ctrl = MPCController(bonus_plan, min_altitude=0.0, recovery_mode=mode)
        flight = fly(np.zeros(6), ctrl, STEPS, pushes=PushModel(first_step=15), seed=0,
                     rng=ForcedPushRng(0, 2, (1.0, -1.0, 1.0)))
        assert loop_metrics(flight.states, ctrl.reference_states[: STEPS + 1]).completed
        return float(flight.states[:, 2].min())

    default = RecoveryMode()
    assert lowest(default) >= -1e-6
    assert lowest(RecoveryMode(bounded_attitude_scale=default.attitude_scale)) < -0.05


def test_recovery_headroom_is_read_off_the_plan_near_the_ground(bonus_plan):
    hover = 2 * 10 / 0.5 - 9.81
    # a plan that only hovers, pushed on v_y alone: the full hover headroom, one step cancels the push
    steady = (np.zeros((31, 6)), np.full((30, 2), HOVER))
    calm = recovery_headroom(*steady, 0.0, PushModel(bound=(1.0, 1.0, 0.0)))
    assert calm.acceleration[0] == pytest.approx(hover) and calm.attitude_error == 0.0
    np.testing.assert_allclose(calm.backoff, altitude_backoff(PushModel.course(), recovery=hover))
    # a pushed rotation costs headroom: the attitude may be off by epsilon while it is stopped
    turned = recovery_headroom(*steady, 0.0, PushModel.course())
    assert 0 < turned.acceleration[0] < hover and turned.attitude_error > 0
    assert turned.backoff[-1] >= calm.backoff[-1]
    # the Bonus plan leaves the loop near the ground, tilted, with one rotor near its limit: a longer ramp
    ctrl = MPCController(bonus_plan, min_altitude=0.0)
    assert ctrl.headroom is not None and ctrl.backoff is ctrl.headroom.backoff
    assert ctrl.backoff[1] == pytest.approx(0.04) and np.all(np.diff(ctrl.backoff) >= 0)
    assert ctrl.backoff[-1] > turned.backoff[-1]
    assert ctrl.headroom.recovery_steps <= 25  # back on the prediction before the next push
    with pytest.raises(ValueError, match="no thrust near the ground"):
        recovery_headroom(np.zeros((31, 6)), np.full((30, 2), 10.0), 0.0, PushModel.course())


def test_the_recovery_keeps_every_corner_push_within_the_backoff(bonus_plan):
    """The derivation on the model: from every plan knot near the ground, each corner of the push box
    on (v_y, omega), flown by the recovery the back-off assumes, never falls more than b(m) below the plan."""
    ctrl = MPCController(bonus_plan, min_altitude=0.0)
    h, X, U = ctrl.headroom, ctrl.reference_states, ctrl.reference_controls
    near = np.flatnonzero(X[:STEPS, 2] < 2 * h.backoff[-1])
    assert near.size > 100
    worst = np.inf
    for k in near:
        for w_vy, w_omega in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)]:
            z = X[k] + np.array([0.0, 0.0, 0.0, w_vy, 0.0, w_omega])  # the push hits knot k's velocities
            for m in range(1, h.recovery_steps + 1):
                u = recovery_thrust(z, X[k + m - 1], U[k + m - 1], h)
                assert np.all((u >= U_MIN) & (u <= U_MAX))
                z = next_state(z, u)
                if X[k + m, 2] < 2 * h.backoff[-1]:
                    worst = min(worst, z[2] - (X[k + m, 2] - h.backoff[min(m, len(h.backoff) - 1)]))
    assert worst >= -1e-9


def test_robust_bonus_flies_a_little_higher_than_the_plan_near_the_ground(bonus_plan):
    ctrl = MPCController(bonus_plan, min_altitude=0.0)
    _, z, u = run(ctrl)
    # the plan stays within 1 cm of the ground before the loop; the MPC climbs to the back-off
    # (a few cm) at once, since the first push comes after step 0
    assert bonus_plan.states[:25, 2].max() < 0.01
    assert 0.02 < (z[2:25, 2] - bonus_plan.states[2:25, 2]).mean() < 0.1
    assert z[:, 2].min() >= -1e-6
    assert loop_metrics(z, bonus_plan.states).completed


def test_nominal_bound_dips_below_the_ground_under_pushes(bonus_plan):
    # without the back-off a push on v_y moves p_y before any thrust can act
    ctrl = MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel(bound=(0, 0, 0)))
    lows = [run(ctrl, disturbance=True, seed=s)[1][:, 2].min() for s in range(3)]
    assert min(lows) < -1e-3


# --------------------------------------------------------------------------- random QP failures


@pytest.mark.parametrize("seed", [0, 5])
@pytest.mark.parametrize("bonus", [False, True])
def test_ten_percent_random_qp_failures_still_complete_the_loop(plan, bonus_plan, seed, bonus):
    ctrl = MPCController(bonus_plan, min_altitude=0.0) if bonus else MPCController(plan)
    with random_qp_failures(0.1, seed=100 + seed) as flaky:
        _, z, u = run(ctrl, disturbance=True, seed=seed)
    assert with_faults(ActiveSetSolver()).__class__ is ActiveSetSolver  # the block is over: no wrapper
    assert flaky.injected > 10
    assert ctrl.stats.failures > 0
    assert_controls_ok(u)
    assert np.all(np.isfinite(z))
    assert loop_metrics(z, ctrl.reference_states[: STEPS + 1]).completed


def test_bonus_keeps_the_ground_when_qps_fail_right_after_a_push(bonus_plan):
    # seed 31 of the fault study: the first QP fails and the push after step 0 comes down at 0.87 m/s;
    # the shifted-plan fallback (hover) dipped 35 mm below the ground there
    ctrl = MPCController(bonus_plan, min_altitude=0.0)
    with random_qp_failures(0.1, seed=10_031):
        _, z, u = run(ctrl, disturbance=True, seed=31)
    assert ctrl.stats.failed[0]
    assert z[:, 2].min() >= -1e-6
    assert_controls_ok(u)
    # every QP fails: the fallback alone (shifted plan, recovery near the ground, altitude guard)
    always = MPCController(bonus_plan, min_altitude=0.0)
    with random_qp_failures(1.0, seed=0):
        _, z, u = run(always, steps=30, disturbance=True, seed=31)
    assert all(always.stats.failed) and z[:, 2].min() >= -1e-6
    assert_controls_ok(u)


def test_altitude_guard_lifts_just_enough_for_the_worst_push():
    z = np.zeros(6)
    hover = np.full(2, HOVER)
    guarded = altitude_guard(z, hover, 0.0, 1.0)
    z2 = next_state(next_state(z, guarded) + np.array([0, 0, 0, -1.0, 0, 0]), hover)
    assert z2[2] == pytest.approx(0.0, abs=1e-12)  # the worst push leaves it exactly on the bound
    assert guarded[0] - guarded[1] == pytest.approx(0.0)  # the differential is kept
    np.testing.assert_array_equal(altitude_guard(z + [0, 0, 1.0, 0, 0, 0], hover, 0.0, 1.0), hover)  # high: no change
    upside_down = z + [0, 0, 0, 0, np.pi, 0]
    np.testing.assert_array_equal(altitude_guard(upside_down, hover, 0.0, 1.0), hover)  # thrust cannot lift


def test_controller_follows_its_own_params():
    heavy = QuadrotorParams(mass=0.6)
    plan = solve_looping(heavy)
    ctrl = MPCController(plan, params=heavy)
    ctrl.reset()
    flight = fly(np.zeros(6), ctrl, 50, params=heavy)
    # simulated with the controller's (heavier) model, the MPC reproduces its own plan
    np.testing.assert_allclose(flight.states, plan.states[:51], atol=1e-6)


# --------------------------------------------------------------------------- recovery mode
def test_recovery_mode_enters_and_leaves_with_hysteresis(plan):
    ctrl = MPCController(plan)  # default RecoveryMode: enter 0.5 m, leave 0.25 m
    hover_i = plan.controls.shape[0] + 10  # past the plan's end: hover at the origin
    for err, expected in ((0.4, False), (0.6, True), (0.3, True), (0.2, False), (0.4, False)):
        z = np.zeros(6)
        z[0] = err
        ctrl(z, hover_i)
        hover_i += 1
        assert ctrl.recovering is expected, err
    assert ctrl.stats.recovering == [False, True, True, False, False]


def test_recovery_weights_scale_only_the_attitude():
    mode = RecoveryMode(attitude_scale=4.0, bounded_attitude_scale=8.0)
    rec, bounded = mode.weights(MPCWeights()), mode.weights(MPCWeights(), bounded=True)
    np.testing.assert_allclose(rec.q, np.array(MPCWeights().q) * [1, 1, 1, 1, 4, 4])
    np.testing.assert_allclose(bounded.q, np.array(MPCWeights().q) * [1, 1, 1, 1, 8, 8])
    assert rec.r == MPCWeights().r and rec.terminal == MPCWeights().terminal


def test_the_bounded_mpc_recovers_with_the_bounded_scale(bonus_plan):
    ctrl = MPCController(bonus_plan, min_altitude=0.0)
    z = np.zeros(6)
    z[2] = 1.0  # 1 m above the hover point
    ctrl(z, bonus_plan.controls.shape[0] + 10)
    assert ctrl.recovering
    scale = RecoveryMode().bounded_attitude_scale
    np.testing.assert_allclose(np.diag(ctrl.problem.Q), np.array(MPCWeights().q) * [1, 1, 1, 1, scale, scale])


def test_recovery_mode_uses_its_own_problem(plan):
    ctrl = MPCController(plan)
    z = np.zeros(6)
    z[2] = -1.0  # 1 m below the hover point
    ctrl(z, plan.controls.shape[0] + 10)
    assert ctrl.recovering
    np.testing.assert_allclose(np.diag(ctrl.problem.Q), np.array(MPCWeights().q) * [1, 1, 1, 1, 5, 5])
    ctrl.reset()
    assert not ctrl.recovering
    np.testing.assert_allclose(np.diag(ctrl.problem.Q), MPCWeights().q)


def test_without_recovery_mode_the_tracking_weights_fly_every_step(plan):
    ctrl = MPCController(plan, recovery_mode=None)
    z = np.zeros(6)
    z[2] = -1.0
    u = ctrl(z, plan.controls.shape[0] + 10)
    assert_controls_ok(u[None])
    assert not ctrl.recovering and ctrl.stats.recovering == [False]


def test_course_pushes_rarely_need_the_recovery_mode(plan):
    """Under the course pushes the flights are (nearly) those of the tracking weights alone."""
    for seed in (0, 1, 2):
        ctrl = MPCController(plan)
        _, z, u = run(ctrl, disturbance=True, seed=seed)
        assert_controls_ok(u)
        assert sum(ctrl.stats.recovering) <= 25, (seed, sum(ctrl.stats.recovering))
        assert loop_metrics(z, ctrl.reference_states[: STEPS + 1]).completed


def test_recovery_mode_keeps_hard_pushes_closer_to_the_start(plan):
    """Pushes 2.5 times the course's: attitude-first weights when far off lose less altitude (seeds
    chosen as hard cases of the benchmark's set, where the tracking weights alone lose metres)."""
    deeper = []
    for seed in (69, 139):
        with_mode = run_one(MPCController(plan), RunSpec(seed, push_scale=2.5))[0]
        without = run_one(MPCController(plan, recovery_mode=None), RunSpec(seed, push_scale=2.5))[0]
        assert with_mode.completed and with_mode.recovery_steps > 0 and without.recovery_steps == 0
        deeper.append(without.deepest_below_start - with_mode.deepest_below_start)
    assert max(deeper) < 0.0, deeper  # each of these runs dips less with the recovery mode


@pytest.mark.parametrize(
    "kwargs",
    [{"enter": 0.0}, {"enter": -1.0}, {"leave": -0.1}, {"enter": 0.2, "leave": 0.3}, {"attitude_scale": 0.0},
     {"attitude_scale": np.nan}, {"bounded_attitude_scale": 0.0}, {"bounded_attitude_scale": np.nan}],
)
def test_recovery_mode_bad_arguments(kwargs):
    with pytest.raises(ValueError):
        RecoveryMode(**kwargs)


def test_recovery_mode_bad_type(plan):
    with pytest.raises(TypeError, match="recovery_mode"):
        MPCController(plan, recovery_mode=0.5)
