"""Tests of the course quadrotor model: parameters, Euler step and its derivatives."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from course_model import course_euler

from quadrotor_lib.course.model import (
    NU,
    NX,
    QuadrotorParams,
    continuous_dynamics,
    dynamics_hessian,
    dynamics_jacobians,
    hover_thrust,
    next_state,
)

PARAMS = QuadrotorParams()


def random_points(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    X = rng.normal(0.0, 1.0, (n, NX))
    X[:, 4] = rng.uniform(-2 * np.pi, 2 * np.pi, n)
    U = rng.uniform(0.0, 10.0, (n, NU))
    return X, U


# --------------------------------------------------------------------------- parameters


def test_course_defaults():
    p = QuadrotorParams()
    assert (p.mass, p.inertia, p.arm, p.gravity, p.dt) == (0.5, 0.1, 0.15, 9.81, 0.04)
    assert (p.u_min, p.u_max) == (0.0, 10.0)
    assert p.steps_per_second == 25
    assert hover_thrust(p) == pytest.approx(0.5 * 0.5 * 9.81)


def test_params_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PARAMS.mass = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("field", ["mass", "inertia", "arm", "gravity", "dt"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_positive_param_raises_naming_field(field, value):
    with pytest.raises(ValueError, match=rf"\b{field}\b"):
        QuadrotorParams(**{field: value})


def test_u_min_above_u_max_raises():
    with pytest.raises(ValueError, match="u_min"):
        QuadrotorParams(u_min=5.0, u_max=1.0)
    with pytest.raises(ValueError, match="u_max"):
        QuadrotorParams(u_max=float("nan"))


def test_equal_thrust_bounds_are_allowed():
    p = QuadrotorParams(u_min=2.0, u_max=2.0)
    assert p.u_min == p.u_max == 2.0


# --------------------------------------------------------------------------- dynamics


def test_hover_is_an_equilibrium():
    u_hover = np.full(NU, PARAMS.mass * PARAMS.gravity / 2)
    x = np.zeros(NX)
    np.testing.assert_allclose(next_state(x, u_hover, PARAMS), x, atol=1e-15)
    np.testing.assert_allclose(continuous_dynamics(x, u_hover, PARAMS), 0.0, atol=1e-15)
    # hover holds anywhere in the plane when level and at rest
    x = np.array([1.3, 0.0, -2.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(next_state(x, u_hover, PARAMS), x, atol=1e-15)
    # and not with less thrust: it falls
    assert next_state(np.zeros(NX), 0.9 * u_hover, PARAMS)[3] < 0


def test_next_state_matches_course_formula():
    X, U = random_points(50, seed=1)
    got = next_state(X, U, PARAMS)
    expected = course_euler(X, U)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-13)


def test_next_state_uses_the_given_params():
    p = QuadrotorParams(mass=0.7, inertia=0.2, arm=0.25, gravity=9.0, dt=0.01)
    X, U = random_points(10, seed=2)
    got = next_state(X, U, p)
    expected = np.array(
        course_euler(X, U, m=0.7, inertia=0.2, r=0.25, g=9.0, dt=0.01)
    )
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-13)
    # the default parameters are used when none are given
    np.testing.assert_allclose(next_state(X, U), next_state(X, U, PARAMS))


def test_single_and_batched_shapes_agree():
    X, U = random_points(7, seed=3)
    Xn = next_state(X, U, PARAMS)
    A, B = dynamics_jacobians(X, U, PARAMS)
    lam = np.random.default_rng(4).normal(size=(7, NX))
    H = dynamics_hessian(X, U, lam, PARAMS)
    assert Xn.shape == (7, NX)
    assert A.shape == (7, NX, NX)
    assert B.shape == (7, NX, NU)
    assert H.shape == (7, NX + NU, NX + NU)
    for k in range(7):
        xs = next_state(X[k], U[k], PARAMS)
        As, Bs = dynamics_jacobians(X[k], U[k], PARAMS)
        Hs = dynamics_hessian(X[k], U[k], lam[k], PARAMS)
        assert xs.shape == (NX,) and As.shape == (NX, NX) and Bs.shape == (NX, NU)
        assert Hs.shape == (NX + NU, NX + NU)
        np.testing.assert_allclose(xs, Xn[k], rtol=1e-15)
        np.testing.assert_allclose(As, A[k], rtol=1e-15)
        np.testing.assert_allclose(Bs, B[k], rtol=1e-15)
        np.testing.assert_allclose(Hs, H[k], rtol=1e-15)


def test_state_and_control_batches_broadcast():
    X, _ = random_points(5, seed=5)
    u = np.array([3.0, 1.0])
    A, B = dynamics_jacobians(X, u, PARAMS)
    A_ref, B_ref = dynamics_jacobians(X, np.tile(u, (5, 1)), PARAMS)
    np.testing.assert_allclose(next_state(X, u, PARAMS), next_state(X, np.tile(u, (5, 1)), PARAMS))
    np.testing.assert_allclose(A, A_ref)
    np.testing.assert_allclose(B, B_ref)
    # and one state over a batch of controls
    _, U = random_points(5, seed=11)
    x = X[0]
    np.testing.assert_allclose(next_state(x, U, PARAMS), next_state(np.tile(x, (5, 1)), U, PARAMS))
    B_one_state = dynamics_jacobians(x, U, PARAMS)[1]
    np.testing.assert_allclose(B_one_state, dynamics_jacobians(np.tile(x, (5, 1)), U, PARAMS)[1])


@pytest.mark.parametrize(
    ("x_shape", "u_shape", "which"),
    [((5,), (2,), "x"), ((4, 7), (4, 2), "x"), ((6,), (3,), "u"), ((4, 6), (4, 1), "u")],
)
def test_wrong_last_dimension_raises(x_shape, u_shape, which):
    x, u = np.zeros(x_shape), np.zeros(u_shape)
    for fn in (next_state, continuous_dynamics, dynamics_jacobians):
        with pytest.raises(ValueError, match=rf"^{which} must have last dimension"):
            fn(x, u, PARAMS)
    with pytest.raises(ValueError, match=rf"^{which} must have last dimension"):
        dynamics_hessian(x, u, np.zeros(NX), PARAMS)


# --------------------------------------------------------------------------- derivatives


def test_jacobians_match_central_differences():
    X, U = random_points(20, seed=6)
    A, B = dynamics_jacobians(X, U, PARAMS)
    h = 1e-6
    A_fd = np.empty_like(A)
    B_fd = np.empty_like(B)
    for j in range(NX):
        e = np.zeros(NX)
        e[j] = h
        A_fd[:, :, j] = (next_state(X + e, U, PARAMS) - next_state(X - e, U, PARAMS)) / (2 * h)
    for j in range(NU):
        e = np.zeros(NU)
        e[j] = h
        B_fd[:, :, j] = (next_state(X, U + e, PARAMS) - next_state(X, U - e, PARAMS)) / (2 * h)
    np.testing.assert_allclose(A, A_fd, rtol=0, atol=1e-7)
    np.testing.assert_allclose(B, B_fd, rtol=0, atol=1e-7)
    # the thrust-angle coupling is really exercised (not a trivially zero block)
    assert np.abs(A[:, 1, 4]).max() > 0.1 and np.abs(A[:, 3, 4]).max() > 0.1


def test_hessian_matches_differences_of_weighted_jacobians():
    X, U = random_points(20, seed=7)
    lam = np.random.default_rng(8).normal(size=(20, NX))

    def weighted_gradient(Xp, Up):
        # gradient of sum_i lam_i F_i with respect to (x, u): [A^T lam, B^T lam]
        A, B = dynamics_jacobians(Xp, Up, PARAMS)
        return np.concatenate([np.einsum("kij,ki->kj", A, lam), np.einsum("kij,ki->kj", B, lam)], axis=1)

    H = dynamics_hessian(X, U, lam, PARAMS)
    h = 1e-6
    H_fd = np.empty_like(H)
    for j in range(NX + NU):
        dx = np.zeros(NX)
        du = np.zeros(NU)
        if j < NX:
            dx[j] = h
        else:
            du[j - NX] = h
        H_fd[:, :, j] = (weighted_gradient(X + dx, U + du) - weighted_gradient(X - dx, U - du)) / (2 * h)
    np.testing.assert_allclose(H, H_fd, rtol=0, atol=1e-7)
    np.testing.assert_allclose(H, np.swapaxes(H, 1, 2), atol=1e-15)
    assert np.abs(H).max() > 1e-2  # not trivially zero


def test_hessian_is_linear_in_the_multiplier():
    X, U = random_points(4, seed=9)
    rng = np.random.default_rng(10)
    l1, l2 = rng.normal(size=(4, NX)), rng.normal(size=(4, NX))
    H = dynamics_hessian(X, U, 2.0 * l1 - 3.0 * l2, PARAMS)
    expected = 2.0 * dynamics_hessian(X, U, l1, PARAMS) - 3.0 * dynamics_hessian(X, U, l2, PARAMS)
    np.testing.assert_allclose(H, expected, atol=1e-14)
    # the position and rate equations are linear: their multipliers give no curvature
    only_linear = np.zeros((4, NX))
    only_linear[:, [0, 2, 4, 5]] = 1.0
    np.testing.assert_allclose(dynamics_hessian(X, U, only_linear, PARAMS), 0.0, atol=0)


def test_params_reject_non_numbers():
    with pytest.raises(TypeError, match="mass"):
        QuadrotorParams(mass="a")
