"""The structured QP of an SQP iteration (quadrotor_lib.engine.solver.qp.OCPQP): its bound-row layout, working-set shift
and products."""

from __future__ import annotations

import numpy as np
import pytest
from solver_systems import double_integrator_with_speed_limit

from quadrotor_lib.engine.ocp import OptimalControlProblem
from quadrotor_lib.engine.solver import OCPQP


def test_bound_row_layout_and_shift():
    problem = double_integrator_with_speed_limit()
    qp = OCPQP(problem)
    N = problem.horizon
    # control upper, control lower (stages 0..N-1), then the state upper bound (stages 1..N)
    assert qp.n_bounds == 2 * N + N
    np.testing.assert_array_equal(qp.bound_stage[:N], np.arange(N))
    np.testing.assert_array_equal(qp.bound_stage[2 * N :], np.arange(1, N + 1))
    assert len(set(qp.bound_key[:N])) == 1 and len(set(qp.bound_key)) == 3
    mask = np.zeros(qp.n_bounds, dtype=bool)
    mask[[3, N + 5, 2 * N + 9]] = True  # u_3 upper, u_5 lower, v_10 upper
    shifted = qp.shift_working_set(mask, 2)
    np.testing.assert_array_equal(np.flatnonzero(shifted), [1, N + 3, 2 * N + 7])
    # stages past the end repeat the last one
    last = np.zeros(qp.n_bounds, dtype=bool)
    last[N - 1] = True
    np.testing.assert_array_equal(np.flatnonzero(qp.shift_working_set(last, 3)), [N - 4, N - 3, N - 2, N - 1])
    np.testing.assert_array_equal(qp.shift_working_set(mask, 0), mask)
    with pytest.raises(ValueError, match="shift"):
        qp.shift_working_set(mask, -1)
    with pytest.raises(ValueError, match="working_set"):
        qp.shift_working_set(mask[:-1], 1)


def test_constraint_transpose_product_is_the_sparse_product():
    """``OCPQP.constraint_transpose_product`` (the SQP's dual residual, without the sparse matrix) equals the
    sparse product to rounding, on several sizes and magnitudes."""
    rng = np.random.default_rng(3)
    for N, nx, nu in ((1, 1, 1), (5, 2, 1), (12, 6, 2), (30, 4, 3)):
        problem = OptimalControlProblem(
            horizon=N, x0=np.zeros(nx), dynamics=lambda X, U: X, dynamics_jacobians=lambda X, U: (None, None),
            Q=np.eye(nx), R=np.eye(nu), Q_terminal=np.eye(nx), x_ref=np.zeros(nx), u_ref=np.zeros(nu),
            u_min=-np.ones(nu), u_max=np.ones(nu))
        qp = OCPQP(problem)
        for scale in (1e-3, 1.0, 1e4):
            A, B = scale * rng.normal(size=(N, nx, nx)), rng.normal(size=(N, nx, nu))
            lam = scale * rng.normal(size=(N + 1, nx))
            expected = qp.constraint_jacobian(A, B).T @ lam.ravel()
            got = qp.constraint_transpose_product(A, B, lam)
            np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
