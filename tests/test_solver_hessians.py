"""Hessian choices of the SQP on systems without a hand-written Hessian.

The cart-pole (4 states, 1 control, force and track bounds) and the pendulum of
``quadrotor_lib/examples.py`` come with hand-written Jacobians *and* Hessians, so each can be
solved with ``hessian="exact"`` and, dropping the Hessian, with the default
``hessian="auto"`` (finite differences of the Jacobians): both must reach the same
optimum in comparable numbers of iterations. No timing is asserted (see the benchmark).
"""

from __future__ import annotations

import numpy as np
import pytest
from solver_systems import (
    backend_alone_and_default,
    cartpole,
    cartpole_dynamics,
    cartpole_hessian,
    cartpole_jacobians,
    finite_difference_jacobians,
    pendulum,
    pendulum_dynamics,
)

from quadrotor_lib.engine.solver import SQPOptions, SQPStatus, solve_sqp
from quadrotor_lib.engine.solver.qp.convexification import convexify
from quadrotor_lib.engine.solver.sqp.hessian import finite_difference_dynamics_hessian, lagrangian_blocks
from quadrotor_lib.engine.solver.sqp.kkt import kkt_measures

# the cart-pole tilted 0.6 rad off upright, 0.6 m off centre: recover and re-centre in 2 s
RECOVERY = dict(x0=np.array([0.6, np.pi - 0.6, 0.0, 0.0]), horizon=40)


def test_cartpole_derivatives_against_central_differences():
    rng = np.random.default_rng(1)
    X, U, L = rng.normal(size=(7, 4)), rng.normal(size=(7, 1)), rng.normal(size=(7, 4))
    A, B = cartpole_jacobians(X, U)
    A_fd, B_fd = finite_difference_jacobians(cartpole_dynamics, 4, 1)(X, U)
    np.testing.assert_allclose(A, A_fd, atol=1e-7)
    np.testing.assert_allclose(B, B_fd, atol=1e-7)
    # the finite-difference Hessian of the solver agrees with the hand-written one
    H_fd = finite_difference_dynamics_hessian(cartpole(), X, U, L, A, B)
    np.testing.assert_allclose(H_fd, cartpole_hessian(X, U, L), atol=1e-4)


def _solve(problem, **options):
    return solve_sqp(problem, options=SQPOptions(max_iterations=500, **options))


@pytest.fixture(scope="module")
def recovery_runs():
    return {
        "exact": _solve(cartpole(**RECOVERY), hessian="exact"),
        "auto": _solve(cartpole(jacobians_only=True, **RECOVERY)),
        "gauss-newton": _solve(cartpole(jacobians_only=True, **RECOVERY), hessian="gauss-newton"),
    }


def test_auto_matches_the_hand_written_hessian_on_the_cartpole(recovery_runs):
    exact, auto = recovery_runs["exact"], recovery_runs["auto"]
    assert exact.converged and auto.converged, (exact.message, auto.message)
    assert {h.hessian for h in auto.history} <= {"finite-difference", "gauss-newton", "positive-curvature"}
    assert "finite-difference" in {h.hessian for h in auto.history}
    np.testing.assert_allclose(auto.controls, exact.controls, atol=1e-5)
    assert auto.cost == pytest.approx(exact.cost, rel=1e-9)
    assert auto.iterations <= 1.5 * exact.iterations
    # the state bound is part of the problem: |p| <= 0.8 holds along the optimum
    assert np.abs(auto.states[:, 0]).max() <= 0.8 + 1e-8


def test_lagrangian_hessian_beats_gauss_newton_on_the_cartpole(recovery_runs):
    gn, auto = recovery_runs["gauss-newton"], recovery_runs["auto"]
    assert gn.status.success, gn.message
    np.testing.assert_allclose(gn.controls, auto.controls, atol=1e-4)
    assert auto.iterations < gn.iterations


@pytest.mark.parametrize(("make", "dynamics", "nx"), [(pendulum, pendulum_dynamics, 2),
                                                      (lambda **kw: cartpole(**RECOVERY, **kw), cartpole_dynamics, 4)])
def test_finite_difference_jacobians_still_converge(make, dynamics, nx):
    """Derivatives from central differences of the dynamics alone (about 1e-10 off)."""
    reference = _solve(make())
    noisy = make(jacobians_only=True, dynamics_jacobians=finite_difference_jacobians(dynamics, nx, 1))
    result = _solve(noisy)
    assert result.converged, result.message
    np.testing.assert_allclose(result.controls, reference.controls, atol=1e-4)


def test_inertia_correction_is_exercised():
    """With every QP sent to Clarabel (which needs a convex QP), the cart-pole swing-up has an
    indefinite reduced Hessian on the way: the Riccati convexification with H + delta I is used."""
    result = _solve(cartpole(jacobians_only=True), qp_solver="clarabel")
    assert result.converged, result.message
    deltas = result.history_array("inertia_delta")
    assert deltas.max() > 0  # H + delta I was needed and passed the inertia test
    assert any(h.convexified for h in result.history)
    assert any(h.hessian_fallback for h in result.history)  # and Gauss-Newton took over where delta > cap
    # recorded per iteration: delta follows the geometric sequence 1e-4 * 8^j
    used = deltas[deltas > 0]
    j = np.log(used / 1e-4) / np.log(8.0)
    np.testing.assert_allclose(j, np.round(j), atol=1e-9)


def _dense_reduced_min_eigenvalue(blocks, terminal, A, B, fixed, delta):
    """Smallest eigenvalue of Z^T (H + delta I) Z, Z a basis of {d: C d = 0, d_F = 0} (dense reference)."""
    from scipy.linalg import block_diag, null_space

    N, ns, _ = blocks.shape
    nx = terminal.shape[0]
    n = N * ns + nx
    H = block_diag(*blocks, terminal) + delta * np.eye(n)
    rows = [np.eye(nx, n)]
    for k in range(N):
        r = np.zeros((nx, n))
        r[:, k * ns : k * ns + nx] = -A[k]
        r[:, k * ns + nx : (k + 1) * ns] = -B[k]
        r[:, (k + 1) * ns : (k + 1) * ns + nx] = np.eye(nx)
        rows.append(r)
    rows.append(np.eye(n)[fixed])
    Z = null_space(np.vstack(rows))
    return np.linalg.eigvalsh(Z.T @ H @ Z)[0] if Z.shape[1] else np.inf


def test_active_set_inertia_matches_the_dense_reduced_hessian():
    """The banded Cholesky test (Finsler) agrees with the eigenvalues of the reduced Hessian, with and
    without fixed variables, on random indefinite stage blocks."""
    from quadrotor_lib.engine.solver.qp.convexification import ActiveSetInertia

    rng = np.random.default_rng(7)
    checked = 0
    for trial in range(40):
        N, nx, nu = int(rng.integers(3, 7)), int(rng.integers(1, 4)), int(rng.integers(1, 3))
        ns = nx + nu
        M = rng.normal(size=(N, ns, ns))
        blocks = 0.5 * (M + np.swapaxes(M, 1, 2)) + rng.uniform(0.0, 2.0) * np.eye(ns)
        terminal = np.diag(rng.uniform(0.5, 2.0, nx))
        A = np.eye(nx) + 0.3 * rng.normal(size=(N, nx, nx))
        B = rng.normal(size=(N, nx, nu))
        n = N * ns + nx
        fixed = np.sort(rng.choice(np.arange(nx, n), size=int(rng.integers(0, N)), replace=False))
        test = ActiveSetInertia(blocks, terminal, A, B, fixed)
        for delta in (0.0, 0.5, 2.0, 8.0):
            reference = _dense_reduced_min_eigenvalue(blocks, terminal, A, B, fixed, delta)
            if abs(reference) < 1e-3:
                continue  # too close to singular to call
            assert test.positive(delta) == (reference > 0), (trial, delta, reference)
            checked += 1
    assert checked > 100


def test_the_pivot_test_of_negative_eigenvalues_agrees_with_eigvalsh():
    """``has_negative_eigenvalue`` (LDL pivots, eigenvalues only where a pivot is near zero) answers as
    ``eigvalsh`` does on definite, indefinite, singular semidefinite and badly scaled blocks, wherever the smallest
    eigenvalue is not within rounding of zero."""
    from quadrotor_lib.engine.solver.qp.convexification import has_negative_eigenvalue

    rng = np.random.default_rng(11)
    answers = set()
    for trial in range(4000):
        n, k = int(rng.integers(1, 9)), int(rng.integers(1, 5))
        M = rng.normal(size=(k, n, max(1, n - trial % 3)))  # rank n - 1 and n - 2: singular blocks
        blocks = M @ np.swapaxes(M, 1, 2) - (trial % 4 == 1) * rng.uniform(0.0, 3.0) * np.eye(n)
        if trial % 4 == 3:
            blocks *= rng.uniform(1e-6, 1e6)
            blocks[:, 0, :] = blocks[:, :, 0] = 0.0
        if trial % 8 == 2:  # badly scaled: a diagonal congruence keeps the inertia
            scale = 10.0 ** rng.uniform(-4, 4, size=(k, n))
            blocks = scale[:, :, None] * blocks * scale[:, None, :]
        eigenvalues = np.linalg.eigvalsh(blocks)
        rounding = 1e-13 * np.abs(eigenvalues).max(initial=1.0)
        expected = bool(eigenvalues[:, 0].min() < 0.0)
        if abs(eigenvalues[:, 0].min()) > rounding:  # eigvalsh's own sign is rounding noise within this
            assert has_negative_eigenvalue(blocks) == expected, trial
        answers.add(expected)
    assert answers == {True, False}


def test_the_positive_curvature_fallback_is_convex_and_keeps_the_positive_part():
    """Gauss-Newton plus the positive part of the dynamics' curvature: positive semidefinite, at least the
    Gauss-Newton blocks, and the Lagrangian blocks themselves where their curvature term is positive semidefinite."""
    from quadrotor_lib.engine.solver.sqp.hessian import with_positive_curvature

    rng = np.random.default_rng(5)
    cost = np.broadcast_to(np.diag([2.0, 0.0, 0.2]), (6, 3, 3)).copy()
    M = rng.normal(size=(6, 3, 3))
    curvature = 0.5 * (M + np.swapaxes(M, 1, 2))  # indefinite
    fallback = with_positive_curvature(cost, cost + curvature)
    assert np.linalg.eigvalsh(fallback).min() > -1e-12
    assert np.linalg.eigvalsh(fallback - cost).min() > -1e-12
    psd = M @ np.swapaxes(M, 1, 2)
    np.testing.assert_allclose(with_positive_curvature(cost, cost + psd), cost + psd, atol=1e-12)
    np.testing.assert_allclose(with_positive_curvature(cost, cost - psd), cost, atol=1e-12)  # clipped, not mirrored


def test_the_fallback_keeps_positive_curvature_only_after_a_full_step():
    """On the unicycle (whose Lagrangian blocks are indefinite at every knot) the fallback after a full step is
    ``positive-curvature``, after a short step Gauss-Newton."""
    from quadrotor_lib.engine import examples

    problem = examples.unicycle()
    U0 = np.zeros((problem.horizon, problem.nu))
    result = solve_sqp(problem, problem.rollout(U0), U0, SQPOptions(hessian="auto"))
    assert result.converged
    kinds = [h.hessian for h in result.history]
    assert "positive-curvature" in kinds
    for before, h in zip(result.history[:-1], result.history[1:], strict=True):
        if h.hessian == "positive-curvature":
            assert before.step_length == 1.0 and h.hessian_fallback
        if h.hessian_fallback and before.step_length < 1.0:
            assert h.hessian == "gauss-newton"


def test_hessian_indefinite_only_along_a_fixed_variable_passes():
    """Negative curvature on a variable the active set holds at its bound does not count."""
    from quadrotor_lib.engine.solver.qp.convexification import ActiveSetInertia

    N, nx, nu = 4, 1, 1
    blocks = np.broadcast_to(np.eye(2), (N, 2, 2)).copy()
    blocks[2, 1, 1] = -5.0  # u_2 has negative curvature
    A, B = np.ones((N, 1, 1)), np.ones((N, 1, 1))
    u2 = 2 * (nx + nu) + nx
    assert not ActiveSetInertia(blocks, np.eye(1), A, B, np.array([], dtype=int)).positive()
    assert ActiveSetInertia(blocks, np.eye(1), A, B, np.array([u2])).positive()


def test_without_multipliers_the_finite_difference_hessian_is_the_cost_hessian_and_costs_no_callback():
    problem = cartpole(jacobians_only=True)
    U = np.zeros((problem.horizon, problem.nu))
    X = problem.rollout(U)
    A, B = problem.dynamics_jacobians(X[:-1], U)
    calls = []
    real = problem.dynamics_jacobians
    problem.dynamics_jacobians = lambda *a: calls.append(1) or real(*a)
    blocks = lagrangian_blocks("finite-difference", problem, X, U, np.zeros_like(X), A=A, B=B)
    np.testing.assert_array_equal(blocks, problem.cost.stage_blocks())
    assert not calls
    lam = np.zeros_like(X)
    lam[3] = 1.0
    assert not np.array_equal(lagrangian_blocks("finite-difference", problem, X, U, lam, A=A, B=B),
                              problem.cost.stage_blocks()) and calls


def test_the_penalty_lands_at_stage_and_terminal_variables():
    from quadrotor_lib.engine.solver.qp.kkt_system import KKTMatrix, kkt_positions

    N, nx, nu = 3, 2, 1
    blocks, terminal = np.zeros((N, nx + nu, nx + nu)), np.zeros((nx, nx))
    var = np.array([2, 3, N * (nx + nu) + 1])  # u_0, x_1[0], x_N[1]
    matrix = KKTMatrix(blocks, terminal, np.zeros((N, nx, nx)), np.zeros((N, nx, nu)))
    penalized = matrix.with_penalty(kkt_positions(var, nx, nu), 7.0)
    pb, pt = penalized.blocks, penalized.terminal
    assert pb[0, 2, 2] == pb[1, 0, 0] == pt[1, 1] == 7.0
    assert np.count_nonzero(pb) == 2 and np.count_nonzero(pt) == 1 and not blocks.any()


def test_a_global_method_alone_holds_the_active_rows_of_an_indefinite_lagrangian():
    """Clarabel alone (no active-set method) on the acrobot, whose Lagrangian Hessian is indefinite along its
    saturated torque: the last iterations are Lagrangian steps of the fixed-set convexification, and the solve
    converges to the default solver's optimum (it stopped at the iteration limit without them)."""
    from quadrotor_lib.engine import examples

    alone, default = backend_alone_and_default(examples.acrobot(), 500)
    assert alone.converged, alone.message
    assert alone.cost == pytest.approx(default.cost, rel=1e-9)
    last = alone.history[-1]
    assert last.hessian == "finite-difference" and last.convexified and not last.hessian_fallback


def test_cartpole_swing_up_converges_superlinearly_at_the_end():
    """Near the optimum the Lagrangian step is taken uncorrected (the inertia test sees the active
    bounds), so the last iterations converge fast instead of at the linear rate of H + delta I."""
    result = _solve(cartpole(jacobians_only=True))
    assert result.converged, result.message
    residual = result.history_array("kkt_residual")
    near = np.flatnonzero(residual < 1e-2)
    assert near.size and result.iterations - near[0] <= 5
    tail = result.history[near[0]:]
    assert all(h.step_length == 1.0 and h.inertia_delta == 0.0 and h.hessian == "finite-difference" for h in tail)


def test_convexified_qp_gives_the_same_step():
    """The Riccati convexification changes the blocks, not the equality-constrained QP."""
    import qpsolvers

    from quadrotor_lib.engine.solver import OCPQP

    problem = cartpole(**RECOVERY)
    qp = OCPQP(problem)
    rng = np.random.default_rng(0)
    X = problem.rollout(np.zeros((problem.horizon, 1))) + 0.01 * rng.normal(size=(problem.horizon + 1, 4))
    U = rng.normal(size=(problem.horizon, 1))
    lam = rng.normal(size=(problem.horizon + 1, 4))
    A, B = problem.dynamics_jacobians(X[:-1], U)
    blocks = lagrangian_blocks("exact", problem, X, U, lam, A=A, B=B)
    defects = problem.dynamics_defects(X, U)
    convex = convexify(blocks + 5.0 * np.eye(5), 2 * problem.Q_terminal + 5.0 * np.eye(4), A, B, -defects[1:])
    assert convex is not None
    assert np.linalg.eigvalsh(convex.blocks)[:, 0].min() > -1e-9
    C, grad, b = qp.constraint_jacobian(A, B), qp.pack(*problem.cost.gradient(X, U)), -defects.ravel()
    shifted = blocks + 5.0 * np.eye(5)
    P0 = qp.hessian_matrix(problem, shifted, terminal=2 * problem.Q_terminal + 5.0 * np.eye(4))
    P1 = qp.hessian_matrix(problem, convex.blocks, terminal=convex.terminal)
    s0 = qpsolvers.solve_problem(qpsolvers.Problem(P0, grad, None, None, C, b), solver="clarabel")
    s1 = qpsolvers.solve_problem(qpsolvers.Problem(P1, grad + qp.stage_vector(convex.gradient_shift), None, None, C, b),
                                 solver="clarabel")
    np.testing.assert_allclose(s1.x, s0.x, atol=1e-7)
    lam1 = convex.multipliers(np.asarray(s1.y).reshape(-1, 4), s1.x[qp.x_idx])
    np.testing.assert_allclose(lam1, np.asarray(s0.y).reshape(-1, 4), atol=1e-6)


def test_scaled_stationarity_follows_the_multipliers():
    dual = np.full(10, 1e-4)
    none = dict(gaps=np.zeros(0), soft=np.zeros(0, bool), rho_soft=0.0, s_max=100.0)
    small = kkt_measures(np.zeros(4), np.zeros(0), dual, np.ones(4), np.zeros(0), **none)
    large = kkt_measures(np.zeros(4), np.zeros(0), dual, np.full(4, 1e4), np.zeros(0), **none)
    assert small.dual_scale == 1.0 and large.dual_scale == pytest.approx(100.0)
    options = SQPOptions(tol_stationarity=1e-5)
    assert not small.converged(options) and large.converged(options)


def test_acceptable_level_is_reported_separately():
    # an unreachable tolerance: the acceptable level (1e-5) is met for 15 iterates first
    result = _solve(pendulum(), tol_stationarity=1e-16, tol_step=1e-300)
    assert result.status is SQPStatus.ACCEPTABLE and result.success and not result.converged
    assert "acceptable" in result.message
