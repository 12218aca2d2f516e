"""The Riccati kernels against the dense KKT matrix of their module docstring, on shapes the systems of the
other tests do not reach (one state or control, more controls than states, one stage)."""

from __future__ import annotations

import numpy as np
import pytest

from quadrotor_lib.engine.solver.qp import riccati


def dense_kkt(H: np.ndarray, HN: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The KKT matrix in KKT order (stage blocks [lambda_k, x_k, u_k], then [lambda_N, x_N])."""
    N, nx, nu = A.shape[0], A.shape[1], B.shape[2]
    block = 2 * nx + nu
    K = np.zeros((N * block + 2 * nx, N * block + 2 * nx))

    def lam(k):
        return slice(k * block, k * block + nx)

    def x(k):
        return slice(k * block + nx, k * block + 2 * nx)

    def w(k):  # [x_k, u_k]
        return slice(k * block + nx, (k + 1) * block)

    K[lam(0), x(0)] = np.eye(nx)
    for k in range(N):
        K[lam(k + 1), x(k + 1)] = np.eye(nx)
        K[lam(k + 1), w(k)] = -np.hstack([A[k], B[k]])
        K[w(k), w(k)] = H[k]
        K[x(k), lam(k)] = np.eye(nx)
        K[w(k), lam(k + 1)] = -np.hstack([A[k], B[k]]).T
    K[x(N), x(N)] = HN
    K[x(N), lam(N)] = np.eye(nx)
    return K


@pytest.mark.parametrize("N, nx, nu", [(1, 1, 1), (1, 3, 1), (2, 1, 3), (5, 3, 4), (3, 6, 2), (20, 2, 2)])
def test_solve_kkt_matvec_and_the_inertia_count_match_the_dense_matrix(N, nx, nu):
    rng = np.random.default_rng(100 * N + 10 * nx + nu)
    M = rng.standard_normal((N, nx + nu, nx + nu))
    H = M @ np.swapaxes(M, 1, 2) + 1e-2 * np.eye(nx + nu)
    HN = 2.0 * np.eye(nx)
    A = np.eye(nx) + 0.3 * rng.standard_normal((N, nx, nx))
    B = rng.standard_normal((N, nx, nu))
    parts, negative = riccati.factor(H, HN, A, B)
    assert negative == 0
    K = dense_kkt(H, HN, A, B)
    rhs = rng.standard_normal(K.shape[0])
    sol, dense = riccati.solve_kkt(parts, A, B, rhs), np.linalg.solve(K, rhs)
    np.testing.assert_allclose(sol, dense, rtol=0, atol=1e-9 * (1.0 + np.abs(dense).max()))
    np.testing.assert_allclose(riccati.matvec(H, HN, A, B, sol), K @ sol, rtol=0, atol=1e-9 * (1.0 + np.abs(sol).max()))
    # H_uu of stage N-1 shifted below zero (its G is H_uu + B^T H_N B): nu negative pivots
    H2 = H.copy()
    G = H[-1, nx:, nx:] + B[-1].T @ HN @ B[-1]
    H2[-1, nx:, nx:] -= (np.linalg.eigvalsh(G).max() + 1.0) * np.eye(nu)
    assert riccati.factor(H2, HN, A, B)[1] == nu
