"""Tests of the course simulator: shapes, Euler steps, the push schedule and input checks."""

from __future__ import annotations

import numpy as np
import pytest

from quadrotor_lib.course.disturbance import PUSHED_STATES, PushModel
from quadrotor_lib.course.model import QuadrotorParams, next_state
from quadrotor_lib.course.simulator import Flight, SimulationError, fly, push_steps, simulate, wrap_angle

# course values, written out here on purpose (independent of the library defaults)
M, I_ROT, R_ARM, G, DT = 0.5, 0.1, 0.15, 9.81, 0.04
HOVER = M * G / 2


def hover(z, i):
    return np.array([HOVER, HOVER])


def euler_step(x, u):
    """Independent explicit Euler step of the planar quadrotor."""
    px, vx, py, vy, th, om = x
    u1, u2 = u
    return np.array(
        [
            px + DT * vx,
            vx + DT * (-(u1 + u2) * np.sin(th) / M),
            py + DT * vy,
            vy + DT * ((u1 + u2) * np.cos(th) / M - G),
            th + DT * om,
            om + DT * (R_ARM * (u1 - u2) / I_ROT),
        ]
    )


def wobbly(z, i):
    """A deterministic, state-dependent, non-hover controller."""
    return np.array([HOVER + 0.3 * np.sin(0.2 * i) - 0.1 * z[4], HOVER - 0.2 * np.cos(0.3 * i) + 0.1 * z[5]])


# --------------------------------------------------------------------------- shapes and time grid


@pytest.mark.parametrize("T", [1, 7, 250])
def test_shapes(T):
    t, z, u = simulate(np.zeros(6), hover, T)
    assert t.shape == (T + 1,)
    assert z.shape == (6, T + 1)
    assert u.shape == (2, T)


def test_time_grid():
    t, _, _ = simulate(np.zeros(6), hover, 250)
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), DT, rtol=0, atol=1e-12)
    assert t[-1] == pytest.approx(10.0, abs=1e-9)


def test_time_grid_custom_dt():
    p = QuadrotorParams(dt=0.05)
    t, _, _ = simulate(np.zeros(6), hover, 20, params=p)
    np.testing.assert_allclose(np.diff(t), 0.05, rtol=0, atol=1e-12)


def test_first_state_is_z0():
    z0 = np.array([0.3, -0.1, 1.2, 0.4, 0.2, -0.5])
    _, z, _ = simulate(z0, wobbly, 10)
    np.testing.assert_array_equal(z[:, 0], z0)


# --------------------------------------------------------------------------- dynamics


@pytest.mark.parametrize("z0", [np.zeros(6), np.array([1.5, 0.0, -2.0, 0.0, 0.0, 0.0])])
def test_hover_stays_at_rest(z0):
    _, z, u = simulate(z0, hover, 250)
    np.testing.assert_allclose(z, np.repeat(z0[:, None], 251, axis=1), rtol=0, atol=1e-10)
    np.testing.assert_array_equal(u, HOVER)


def test_euler_step_matches_independent_formula():
    z0 = np.array([0.3, -0.1, 1.2, 0.4, 0.2, -0.5])
    _, z, u = simulate(z0, wobbly, 40)
    for i in range(40):
        np.testing.assert_allclose(z[:, i + 1], euler_step(z[:, i], u[:, i]), rtol=1e-12, atol=1e-12)


def test_single_step_by_hand():
    # tilted, spinning, unequal thrusts: every term of the dynamics is exercised
    z0 = np.array([1.0, 2.0, 3.0, -1.0, 0.5, 0.7])
    _, z, _ = simulate(z0, lambda z, i: np.array([4.0, 1.0]), 1)
    T = 5.0
    expected = [
        1.0 + DT * 2.0,
        2.0 - DT * T * np.sin(0.5) / M,
        3.0 + DT * (-1.0),
        -1.0 + DT * (T * np.cos(0.5) / M - G),
        0.5 + DT * 0.7,
        0.7 + DT * R_ARM * 3.0 / I_ROT,
    ]
    np.testing.assert_allclose(z[:, 1], expected, rtol=1e-12, atol=1e-12)


def test_controller_called_with_state_and_index_in_order():
    calls = []

    def ctrl(z, i):
        calls.append((i, z.copy()))
        return wobbly(z, i)

    _, z, _ = simulate(np.zeros(6), ctrl, 12)
    assert [c[0] for c in calls] == list(range(12))
    for i, zi in calls:
        np.testing.assert_array_equal(zi, z[:, i])


def test_controller_cannot_corrupt_the_record():
    def vandal(z, i):
        z[:] = 123.0  # mutating its argument must not change the simulation
        return np.array([HOVER, HOVER])

    _, z, _ = simulate(np.zeros(6), vandal, 5)
    np.testing.assert_allclose(z, 0.0, atol=1e-10)


@pytest.mark.parametrize("thrust", [[11.0, 11.0], [-1.0, 12.5]])
def test_thrusts_applied_as_given_no_clipping(thrust):
    _, z, u = simulate(np.zeros(6), lambda z, i: np.array(thrust), 10)
    np.testing.assert_array_equal(u, np.repeat(np.array(thrust)[:, None], 10, axis=1))
    for i in range(10):
        np.testing.assert_allclose(z[:, i + 1], euler_step(z[:, i], thrust), rtol=1e-12, atol=1e-12)


def test_controller_may_return_list():
    _, _, u = simulate(np.zeros(6), lambda z, i: [HOVER, HOVER], 3)
    np.testing.assert_array_equal(u, HOVER)


# --------------------------------------------------------------------------- pushes


def _jumps(z, u):
    T = u.shape[1]
    return np.stack([z[:, i + 1] - next_state(z[:, i], u[:, i]) for i in range(T)], axis=1)


def test_push_schedule_and_components():
    T = 110
    _, z, u = simulate(np.zeros(6), hover, T, disturbance=True, seed=3)
    jumps = _jumps(z, u)
    pushed = np.flatnonzero(np.any(jumps != 0.0, axis=0))
    np.testing.assert_array_equal(pushed, [0, 25, 50, 75, 100])
    np.testing.assert_array_equal(pushed, push_steps(T))
    other = [k for k in range(6) if k not in (1, 3, 5)]
    assert np.all(jumps[other, :] == 0.0)
    for i in pushed:
        assert np.all(jumps[[1, 3, 5], i] != 0.0)
        assert np.all(np.abs(jumps[[1, 3, 5], i]) <= 1.0)
    assert PUSHED_STATES == (1, 3, 5)


def test_push_components_within_unit_interval_many_seeds():
    all_pushes = []
    for seed in range(20):
        _, z, u = simulate(np.zeros(6), hover, 26, disturbance=True, seed=seed)
        jumps = _jumps(z, u)
        all_pushes.append(jumps[[1, 3, 5]][:, [0, 25]])
    pushes = np.concatenate(all_pushes, axis=1)
    assert np.all(pushes >= -1.0 - 1e-12) and np.all(pushes <= 1.0 + 1e-12)
    # both signs occur, and they are not all tiny (uniform on [-1, 1], not a constant)
    assert pushes.min() < -0.3 and pushes.max() > 0.3


def test_first_push_is_visible_in_first_state():
    _, z, _ = simulate(np.zeros(6), hover, 1, disturbance=True, seed=0)
    assert np.all(z[[1, 3, 5], 1] != 0.0)
    np.testing.assert_array_equal(z[[0, 2, 4], 1], 0.0)


def test_push_steps_helper():
    np.testing.assert_array_equal(push_steps(250), np.arange(0, 250, 25))
    np.testing.assert_array_equal(push_steps(1), [0])
    np.testing.assert_array_equal(push_steps(50, QuadrotorParams(dt=0.05)), [0, 20, 40])


def test_no_disturbance_ignores_seed():
    a = simulate(np.zeros(6), wobbly, 60, seed=0)
    b = simulate(np.zeros(6), wobbly, 60, seed=1)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


# --------------------------------------------------------------------------- reproducibility


def test_same_seed_same_run():
    a = simulate(np.zeros(6), wobbly, 80, disturbance=True, seed=42)
    b = simulate(np.zeros(6), wobbly, 80, disturbance=True, seed=42)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_different_seeds_differ():
    _, za, _ = simulate(np.zeros(6), wobbly, 80, disturbance=True, seed=1)
    _, zb, _ = simulate(np.zeros(6), wobbly, 80, disturbance=True, seed=2)
    assert not np.array_equal(za, zb)
    assert not np.array_equal(za[:, 1], zb[:, 1])  # already the first push differs


def test_rng_equivalent_to_seed():
    _, za, ua = simulate(np.zeros(6), wobbly, 80, disturbance=True, seed=7)
    _, zb, ub = simulate(np.zeros(6), wobbly, 80, disturbance=True, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(za, zb)
    np.testing.assert_array_equal(ua, ub)


def test_rng_takes_precedence_over_seed_and_is_consumed():
    rng = np.random.default_rng(11)
    _, z1, _ = simulate(np.zeros(6), hover, 30, disturbance=True, seed=0, rng=rng)
    _, z_ref, _ = simulate(np.zeros(6), hover, 30, disturbance=True, seed=11)
    np.testing.assert_array_equal(z1, z_ref)
    # the same generator continues its stream: the next run gets new pushes
    _, z2, _ = simulate(np.zeros(6), hover, 30, disturbance=True, rng=rng)
    assert not np.array_equal(z1, z2)


def test_pushes_independent_of_controller():
    # the push sequence depends only on the generator, not on the controls
    _, za, ua = simulate(np.zeros(6), hover, 60, disturbance=True, seed=5)
    _, zb, ub = simulate(np.zeros(6), wobbly, 60, disturbance=True, seed=5)
    ja, jb = _jumps(za, ua), _jumps(zb, ub)
    steps = push_steps(60)
    np.testing.assert_allclose(ja[:, steps], jb[:, steps], rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- errors


def test_simulation_error_is_value_error():
    assert issubclass(SimulationError, ValueError)


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((2, 1)), np.float64(1.0), np.zeros((1, 2))])
def test_wrong_control_shape_raises_naming_step(bad):
    def ctrl(z, i):
        return bad if i == 4 else np.array([HOVER, HOVER])

    with pytest.raises(SimulationError, match=r"step 4"):
        simulate(np.zeros(6), ctrl, 10)


@pytest.mark.parametrize("bad", [[np.nan, HOVER], [HOVER, np.inf], [-np.inf, np.nan]])
def test_nonfinite_control_raises_naming_step(bad):
    def ctrl(z, i):
        return np.array(bad) if i == 6 else np.array([HOVER, HOVER])

    with pytest.raises(SimulationError, match=r"step 6"):
        simulate(np.zeros(6), ctrl, 10)


def test_bad_control_at_step_zero():
    with pytest.raises(SimulationError, match=r"step 0"):
        simulate(np.zeros(6), lambda z, i: np.array([np.nan, np.nan]), 5)


@pytest.mark.parametrize("z0", [np.zeros(5), np.zeros(7), np.zeros((6, 1)), np.zeros((1, 6))])
def test_bad_z0_shape(z0):
    with pytest.raises(ValueError):
        simulate(z0, hover, 5)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_nonfinite_z0(value):
    z0 = np.zeros(6)
    z0[2] = value
    with pytest.raises(ValueError):
        simulate(z0, hover, 5)


@pytest.mark.parametrize("T", [0, -1, 2.5, True])
def test_bad_horizon_length(T):
    with pytest.raises(ValueError):
        simulate(np.zeros(6), hover, T)


def test_numpy_integer_horizon_accepted():
    t, z, u = simulate(np.zeros(6), hover, np.int64(4))
    assert t.shape == (5,) and z.shape == (6, 5) and u.shape == (2, 4)


# --------------------------------------------------------------------------- the course pushes, reproduced


def course_simulate(z0, controller, horizon_length, disturbance=False, seed=None):
    """The course's loop, written out independently (uniform(-1, 1) on vx, vy, omega every 25 steps)."""
    rng = np.random.default_rng(seed)
    z = np.zeros((6, horizon_length + 1))
    u = np.zeros((2, horizon_length))
    z[:, 0] = z0
    for i in range(horizon_length):
        u[:, i] = controller(z[:, i], i)
        z[:, i + 1] = euler_step(z[:, i], u[:, i])
        if disturbance and i % 25 == 0:
            z[[1, 3, 5], i + 1] += rng.uniform(-1.0, 1.0, 3)
    return z, u


@pytest.mark.parametrize("seed", [0, 7])
def test_matches_the_course_loop_bit_for_bit(seed):
    _, z, u = simulate(np.zeros(6), wobbly, 120, disturbance=True, seed=seed)
    z_ref, u_ref = course_simulate(np.zeros(6), wobbly, 120, disturbance=True, seed=seed)
    np.testing.assert_allclose(z, z_ref, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(u, u_ref)


@pytest.mark.parametrize("scale", [0.0, 0.5, 2.5])
def test_push_scale_scales_the_uniform_interval(scale):
    _, z1, u1 = simulate(np.zeros(6), hover, 80, disturbance=True, seed=4)
    _, zs, us = simulate(np.zeros(6), hover, 80, disturbance=True, seed=4, push_scale=scale)
    j1, js = _jumps(z1, u1), _jumps(zs, us)
    np.testing.assert_allclose(js[[1, 3, 5]][:, [0, 25, 50, 75]], scale * j1[[1, 3, 5]][:, [0, 25, 50, 75]],
                               atol=1e-12)


def test_push_scale_is_checked():
    with pytest.raises(ValueError, match="push_scale"):
        simulate(np.zeros(6), hover, 5, disturbance=True, push_scale=-1.0)
    with pytest.raises(TypeError, match="push_scale"):
        simulate(np.zeros(6), hover, 5, disturbance=True, push_scale="big")


def test_fly_is_the_time_major_simulate():
    flight = fly(np.zeros(6), wobbly, 60, pushes=PushModel.course(), seed=2)
    t, z, u = simulate(np.zeros(6), wobbly, 60, disturbance=True, seed=2)
    np.testing.assert_array_equal(flight.states, z.T)
    np.testing.assert_array_equal(flight.controls, u.T)
    np.testing.assert_array_equal(flight.push_steps, [0, 25, 50])
    jump = flight.states[26] - next_state(flight.states[25], flight.controls[25])
    np.testing.assert_allclose(jump[[1, 3, 5]], flight.pushes[25], atol=1e-14)
    back = Flight.from_course(t, z, u, flight.pushes)
    np.testing.assert_array_equal(back.states, flight.states)
    np.testing.assert_array_equal(back.to_course()[1], z)


def test_flight_from_course_checks_the_layout():
    t, z, u = simulate(np.zeros(6), hover, 6)
    with pytest.raises(ValueError, match="expected"):
        Flight.from_course(t, z.T, u)


def test_push_model_checks_and_schedule():
    model = PushModel(bound=(0.5, 1.0, 2.0), period=10, first_step=3)
    np.testing.assert_array_equal(model.push_steps(35), [3, 13, 23, 33])
    assert PushModel(period=None).is_push_step(np.arange(4)).all()
    assert PushModel(bound=(0, 0, 0)).is_zero
    assert PushModel.course(scale=2.0).bound == (2.0, 2.0, 2.0)
    with pytest.raises(ValueError, match="bound"):
        PushModel(bound=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="period"):
        PushModel(period=0)
    with pytest.raises(ValueError, match="bound"):
        PushModel(bound=(1.0, 1.0))


def test_wrap_angle():
    z = np.zeros((3, 6))
    z[:, 4] = [7.0, -4.0, np.pi / 2]
    w = wrap_angle(z)
    assert np.all((w[:, 4] >= -np.pi) & (w[:, 4] < np.pi))
    np.testing.assert_allclose(np.cos(w[:, 4]), np.cos(z[:, 4]))
    np.testing.assert_array_equal(w[:, [0, 1, 2, 3, 5]], z[:, [0, 1, 2, 3, 5]])
