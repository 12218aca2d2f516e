"""The RTI feedback gain and the active-set helper of quadrotor_lib.course.analysis."""

import copy

import numpy as np
import pytest

import quadrotor_lib as ql
from quadrotor_lib.course.analysis import active_bounds, riccati_gains, rti_linearization

P = ql.QuadrotorParams()


@pytest.fixture(scope="module")
def controller_at_step(plan):
    """An RTI controller flown undisturbed for 40 steps (mid-loop, thrusts inside the bounds)."""
    mpc = ql.MPCController(plan, P)
    z = np.zeros(6)
    for i in range(40):
        z = ql.next_state(z, mpc(z, i), P)
    return mpc, z, 40


def test_gain_matches_finite_differences_of_the_controller(controller_at_step):
    mpc, z, i = controller_at_step
    X, U = rti_linearization(mpc, z, i)
    w = mpc.weights
    K0 = riccati_gains(X, U, w.Q, w.R, w.terminal_weight(P), P)[0]
    base = copy.deepcopy(mpc)(z, i)
    assert np.all((base > P.u_min + 0.5) & (base < P.u_max - 0.5))  # unsaturated: the law is affine
    eps = 1e-5
    fd = np.empty((2, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = eps
        fd[:, j] = (copy.deepcopy(mpc)(z + e, i) - base) / eps
    np.testing.assert_allclose(fd, K0, atol=1e-3 * np.abs(K0).max())


def test_gain_at_hover_is_the_lqr_gain():
    # along the hover the recursion converges to the stationary LQR gain of the same weights
    from scipy.linalg import solve_discrete_are

    w = ql.MPCWeights()
    X = np.zeros((201, 6))
    U = np.full((200, 2), P.mass * P.gravity / 2)
    A, B = ql.dynamics_jacobians(X[0], U[0], P)
    S = solve_discrete_are(A, B, w.Q, w.R)
    K_lqr = -np.linalg.solve(w.R + B.T @ S @ B, B.T @ S @ A)
    K = riccati_gains(X, U, w.Q, w.R, w.terminal_weight(P), P)
    np.testing.assert_allclose(K[0], K_lqr, rtol=1e-8, atol=1e-8)


def test_riccati_gains_rejects_bad_shapes():
    with pytest.raises(ValueError, match="states"):
        riccati_gains(np.zeros((3, 6)), np.zeros((3, 2)), np.eye(6), np.eye(2), np.eye(6))
    with pytest.raises(ValueError, match="R"):
        riccati_gains(np.zeros((4, 6)), np.zeros((3, 2)), np.eye(6), np.eye(3), np.eye(6))


def test_rti_linearization_needs_a_previous_call():
    mpc = ql.MPCController((np.zeros((3, 6)), np.full((2, 2), 2.4525)), P, horizon=2)
    with pytest.raises(ValueError, match="not been called"):
        rti_linearization(mpc, np.zeros(6), 0)


def test_active_bounds_signs():
    u = np.array([[10.0, 5.0], [0.0, 10.0], [3.0, 0.0]])
    z = np.array([[-2.0, 0.0], [1.0, -1.0], [0.0, 0.0]])
    np.testing.assert_array_equal(active_bounds(u, z, P), [[1, 0], [-1, 1], [0, 0]])
    with pytest.raises(ValueError, match="same shape"):
        active_bounds(u, z[:2], P)


def test_rti_linearization_lifts_the_measured_angle_as_the_controller_does(controller_at_step):
    mpc, z, i = controller_at_step
    X, U = rti_linearization(mpc, z, i)
    for turns in (-1, 2):
        shifted = z.copy()
        shifted[4] += 2 * np.pi * turns
        X2, U2 = rti_linearization(mpc, shifted, i)
        np.testing.assert_allclose(X2, X, atol=1e-12)
        np.testing.assert_array_equal(U2, U)
