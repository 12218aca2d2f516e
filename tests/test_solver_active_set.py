"""The active-set path of the QP (quadrotor_lib.engine.solver.qp.active_set) against Clarabel.

The QPs are the ones the looping MPC solves in disturbed closed loop (Part 2 and the
robust Bonus, with soft altitude rows), captured as the controller flies; the reference is
Clarabel on the same QP with every bound row and tight tolerances.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import qpsolvers
from solver_systems import TIGHT, cartpole, double_integrator

import quadrotor_lib.engine.solver.qp.active_set as active_set
from quadrotor_lib.course.disturbance import PushModel
from quadrotor_lib.course.mpc import MPCController
from quadrotor_lib.course.simulator import fly
from quadrotor_lib.engine.solver import OCPQP, QPEffort, SQPOptions, make_qp_solver, solve_sqp
from quadrotor_lib.engine.solver.qp import QPStatus
from quadrotor_lib.engine.solver.qp.active_set import ActiveSetSolver, active_set_solve
from quadrotor_lib.engine.solver.qp.active_set_steps import Penalty, fixed_solve
from quadrotor_lib.engine.solver.qp.interface import QPData, QPSolution
from quadrotor_lib.engine.solver.qp.kkt_system import REFINEMENTS
from quadrotor_lib.engine.solver.qp.qpsolvers_backend import QpsolversSolver


def _captured_qps(plan, min_altitude, steps=60, seed=0):
    """(QP data, KKT solves it took) of every active-set solve of a disturbed run."""
    ctrl = MPCController(plan, min_altitude=min_altitude)
    calls = []
    real = ActiveSetSolver.solve

    def spy(self, data):
        out = real(self, data)
        calls.append((data, out.effort.kkt_solves))
        return out

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(ActiveSetSolver, "solve", spy)
        fly(np.zeros(6), ctrl, steps, pushes=PushModel.course(), seed=seed)
    return calls


@pytest.fixture(scope="module", params=[None, 0.0], ids=["part2", "bonus"])
def mpc_qps(request):
    plan = request.getfixturevalue("plan" if request.param is None else "bonus_plan")
    return _captured_qps(plan, request.param)


def _clarabel_full_qp(data):
    """The QP with every bound row, by Clarabel with tight tolerances: (d, y, z, slack sum)."""
    sol = QpsolversSolver("clarabel", TIGHT, adaptive_tolerance=False).solve(replace(data, curvature_threshold=None))
    assert sol.solved
    return sol.step, sol.lam, sol.z, sol.slack.sum()


def _pick(calls, count=8):
    """The hardest QPs of the run (most active-set iterations) and a few ordinary ones."""
    order = np.argsort([-its for _, its in calls], kind="stable")
    return [calls[i][0] for i in list(order[:count]) + list(order[-2:])]


def test_active_set_solution_is_the_qp_solution(mpc_qps):
    stalled = 0
    for data in _pick(mpc_qps):
        qp, H, C, q, rho, gaps = data.qp, data.hessian_csc, data.jacobian_csc, data.gradient, data.soft_price, data.gaps
        sol = active_set_solve(data, 50)
        if not sol.solved:  # it stalls (STALL_LIMIT): the cascade's interior point and its polish take the QP
            stalled += 1
            sol = make_qp_solver("default").solve(data)
        assert sol.solved
        d, _, _, slack = _clarabel_full_qp(data)
        scale = 1.0 + np.abs(d).max()
        np.testing.assert_allclose(sol.step, d, rtol=0, atol=1e-6 * scale)  # the primal solution is unique
        assert sol.slack.sum() == pytest.approx(slack, abs=1e-8)
        # the multipliers need not be Clarabel's (on a degenerate QP they are not unique), but
        # they must make the point a KKT point: stationarity, signs, complementarity
        lam, z = sol.lam.ravel(), sol.z
        stationarity = H @ sol.step + q + C.T @ lam + qp.bound_multipliers(z)
        assert np.abs(stationarity).max() <= 1e-8 * (1.0 + np.abs(q).max() + np.abs(lam).max())
        assert z.min() >= 0.0 and z[qp.bound_soft].max(initial=0.0) <= rho
        excess = qp.bound_sign * sol.step[qp.bound_var] - gaps
        assert excess[~qp.bound_soft].max(initial=-1.0) <= 1e-9 * scale  # feasible for every row
        hard = ~qp.bound_soft
        assert np.abs(z[hard] * excess[hard]).max(initial=0.0) <= 1e-7 * (1.0 + z.max(initial=0.0))
    assert stalled <= 2  # the hardest QPs of the run: most settle in the active set itself


def test_start_set_does_not_change_the_solution(mpc_qps):
    data = _pick(mpc_qps)[0]
    start = data.working_set
    cold = active_set_solve(replace(data, working_set=np.zeros_like(start)), 60)
    warm = active_set_solve(data, 60)
    everything = active_set_solve(replace(data, working_set=np.ones_like(start)), 60)
    for other in (cold, everything):
        assert other.solved
        np.testing.assert_allclose(other.step, warm.step, rtol=0, atol=1e-8 * (1.0 + np.abs(warm.step).max()))


def test_a_budget_below_one_kkt_solve_is_an_error(mpc_qps):
    with pytest.raises(ValueError, match="max_iterations"):
        ActiveSetSolver(0)
    with pytest.raises(ValueError, match="max_iterations"):
        active_set_solve(mpc_qps[0][0], 0)


def _fixed_solve(kkt, matrix, base, fixed, values):
    """``(d, lambda, negative pivots)`` of the KKT solve with the variables ``fixed`` at ``values``; None when the
    fixed set is degenerate and inconsistent."""
    pos = kkt.pos_w[fixed]
    ok, x = fixed_solve(matrix, base, pos, np.asarray(values, float), np.zeros(kkt.n),
                        Penalty(matrix.penalty(), REFINEMENTS))
    return (x[kkt.pos_w], x[kkt.pos_lam], matrix.factor(pos, matrix.penalty()).negative) if ok else None


def test_kkt_solve_with_fixed_variables_matches_a_dense_solve(mpc_qps):
    """The Riccati solve of the KKT system with fixed variables against NumPy's dense solve of the same system
    (the fixed variables eliminated)."""
    data = mpc_qps[-1][0]
    qp, q, b = data.qp, data.gradient, data.rhs
    kkt = qp.kkt
    matrix = kkt.assemble(data.hessian, data.jacobian)
    H, C = qp.hessian_csc(data.hessian).toarray(), qp.constraint_csc(data.jacobian).toarray()
    rng = np.random.default_rng(1)
    for size in (0, 3, 12):
        fixed = rng.choice(qp.u_idx.ravel(), size, replace=False)
        values = rng.normal(size=size)
        d, lam, negative = _fixed_solve(kkt, matrix, kkt.stacked(-q, b), fixed, values)
        free = np.setdiff1d(np.arange(qp.n_w), fixed)
        K = np.block([[H[np.ix_(free, free)], C[:, free].T], [C[:, free], np.zeros((qp.n_eq, qp.n_eq))]])
        rhs = np.concatenate([-q[free] - H[np.ix_(free, fixed)] @ values, b - C[:, fixed] @ values])
        dense = np.linalg.solve(K, rhs)
        np.testing.assert_allclose(d[free], dense[: free.size], rtol=0, atol=1e-8 * (1.0 + np.abs(dense).max()))
        np.testing.assert_allclose(lam, dense[free.size :], rtol=0, atol=1e-6 * (1.0 + np.abs(dense).max()))
        np.testing.assert_allclose(d[fixed], values, rtol=0, atol=1e-10)
        assert negative == 0  # the MPC's QP is convex: the reduced Hessian is positive definite


def test_degenerate_fixed_set():
    """Fixing a variable the dynamics already determine: consistent values solve, others raise."""
    problem = double_integrator()
    qp = OCPQP(problem)
    kkt = qp.kkt
    N, nx = qp.N, qp.nx
    A = np.broadcast_to(np.array([[1.0, 0.1], [0.0, 1.0]]), (N, nx, nx))
    B = np.broadcast_to(np.array([[0.0], [0.1]]), (N, nx, 1))
    C = qp.constraint_jacobian(A, B)
    H = qp.hessian_matrix(problem, np.tile(np.eye(nx + 1), (N, 1, 1)))
    matrix = kkt.assemble(H.data, C.data)
    b = np.zeros(qp.n_eq)
    b[:nx] = [0.3, -0.2]  # d_x0
    # position at x_1 is x0 position + 0.1 * x0 velocity = 0.28, whatever u_0
    fixed = np.array([qp.x_idx[1, 0], qp.u_idx[0, 0]])
    d, _, _ = _fixed_solve(kkt, matrix, kkt.stacked(np.zeros(qp.n_w), b), fixed, np.array([0.28, 0.5]))
    np.testing.assert_allclose(d[fixed], [0.28, 0.5], atol=1e-12)
    np.testing.assert_allclose(C @ d, b, atol=1e-10)
    assert _fixed_solve(kkt, matrix, kkt.stacked(np.zeros(qp.n_w), b), fixed, np.array([0.5, 0.5])) is None


@pytest.mark.parametrize("interior_point", [True, False], ids=["interior-point", "backend"])
def test_fallback_takes_over_when_the_set_does_not_settle(mpc_qps, monkeypatch, interior_point):
    """With one active-set iteration the hard QPs do not settle; the interior-point method (or, without it,
    the backend) then solves them, to the same optimum."""
    assert not active_set_solve(_pick(mpc_qps)[0], 1).solved
    calls = []
    real = qpsolvers.solve_problem

    def counting(*a, **kw):
        calls.append(1)
        return real(*a, **kw)

    monkeypatch.setattr(qpsolvers, "solve_problem", counting)
    cold = np.zeros((double_integrator().horizon + 1, 2)) + 0.1
    options = SQPOptions(hessian="gauss-newton", qp_solver=make_qp_solver(
        "default", active_set_iterations=1, interior_point_iterations=50 if interior_point else 0))
    one = solve_sqp(double_integrator(), cold, options=options)
    n_backend = len(calls)
    many = solve_sqp(double_integrator(), cold, options=SQPOptions(hessian="gauss-newton"))
    assert one.converged and many.converged
    taken_over = [h for h in one.history if not h.active_set and h.qp_status != "converged"]
    assert taken_over
    if interior_point:
        assert n_backend == 0 and all(h.qp_status.startswith("interior point") for h in taken_over)
    else:
        assert n_backend >= 1
    # the fallbacks stop at their tolerances: on this nearly flat QP the controls agree to 1e-4
    assert one.cost == pytest.approx(many.cost, rel=1e-8)
    np.testing.assert_allclose(one.controls, many.controls, rtol=0, atol=1e-4)


@pytest.mark.parametrize("min_altitude", [None, 0.0], ids=["part2", "bonus"])
def test_closed_loop_same_as_with_every_qp_in_clarabel(min_altitude, request):
    plan = request.getfixturevalue("plan" if min_altitude is None else "bonus_plan")
    runs = []
    for method in ("default", "clarabel"):
        ctrl = MPCController(plan, min_altitude=min_altitude,
                             sqp_options=SQPOptions(hessian="gauss-newton", qp_solver=method))
        runs.append(fly(np.zeros(6), ctrl, 250, pushes=PushModel.course(), seed=3))
        stats = ctrl.stats
        if method == "default":
            assert sum(stats.backend_solves) < 0.05 * len(stats.backend_solves)  # the backend is rarely needed
        else:
            assert np.mean(np.array(stats.backend_solves) >= 1) > 0.95 and max(stats.kkt_solves) == 0
    # Clarabel stops at its tolerance; the closed loops agree to well below the thrust scale
    np.testing.assert_allclose(runs[0].controls, runs[1].controls, rtol=0, atol=1e-3)


def _random_linear_ocp(seed: int, soft: bool) -> object:
    """A random linear OCP (3 states, 2 controls, N = 15) with control and state bounds."""
    from quadrotor_lib.engine.ocp import OptimalControlProblem

    rng = np.random.default_rng(seed)
    nx, nu, N = 3, 2, 15
    A = np.eye(nx) + 0.1 * rng.normal(size=(nx, nx))
    B = 0.1 * rng.normal(size=(nx, nu))
    Q = np.diag(rng.uniform(0.0, 10.0, nx) * (rng.random(nx) < 0.8))  # possibly singular
    x_min = np.full((N + 1, nx), -np.inf)
    x_max = np.full((N + 1, nx), np.inf)
    x_max[:, 0] = rng.uniform(0.2, 1.0)
    x_min[:, 1] = -rng.uniform(0.2, 1.0)

    def dynamics(X, U):
        return X @ A.T + U @ B.T

    def jacobians(X, U):
        n = len(X)
        return np.broadcast_to(A, (n, nx, nx)).copy(), np.broadcast_to(B, (n, nx, nu)).copy()

    return OptimalControlProblem(
        horizon=N, x0=rng.uniform(-0.1, 0.1, nx), dynamics=dynamics, dynamics_jacobians=jacobians,
        Q=Q, R=np.diag(rng.uniform(0.01, 1.0, nu)), Q_terminal=10 * np.eye(nx),
        x_ref=np.tile(rng.normal(scale=2.0, size=nx), (N + 1, 1)), u_ref=np.zeros((N, nu)),
        u_min=-rng.uniform(0.5, 2.0, nu), u_max=rng.uniform(0.5, 2.0, nu), x_min=x_min, x_max=x_max,
        state_bound_penalty=1e3 if soft else None, name=f"random linear {seed}",
    )


@pytest.mark.parametrize("soft", [False, True], ids=["hard", "soft"])
def test_random_linear_ocps_match_clarabel(soft):
    """On random convex OCPs of another size, with hard or soft state bounds, the active-set path and
    Clarabel (tight tolerances) give the same solution, and the same status when the QP is infeasible."""
    agree = 0
    for seed in range(20):
        problem = _random_linear_ocp(seed, soft)
        base = {"hessian": "gauss-newton", "max_iterations": 3}
        ours = solve_sqp(problem, options=SQPOptions(**base))
        ref = solve_sqp(problem, options=SQPOptions(**base, qp_solver=make_qp_solver("clarabel", **TIGHT)))
        assert ours.status == ref.status, (seed, ours.message, ref.message)
        if ref.converged:
            np.testing.assert_allclose(ours.controls, ref.controls, rtol=0, atol=1e-6, err_msg=f"seed {seed}")
            assert ours.cost == pytest.approx(ref.cost, rel=1e-8)  # soft rows: violations at the 1e-9 tolerance
            agree += 1
    assert agree >= 10


def test_unbounded_qp_is_not_reported_solved():
    """A QP without a minimizer (singular Hessian, gradient outside its range) gives a numerically
    singular KKT matrix whose LU LAPACK accepts: the residual test must refuse it."""
    from quadrotor_lib.engine.ocp import OptimalControlProblem

    problem = OptimalControlProblem(
        horizon=1, x0=np.zeros(1), dynamics=lambda X, U: X,
        dynamics_jacobians=lambda X, U: (np.ones((len(X), 1, 1)), np.zeros((len(X), 1, 2))),
        Q=np.eye(1), R=np.eye(2), Q_terminal=np.eye(1), x_ref=np.zeros((2, 1)), u_ref=np.zeros((1, 2)),
        u_min=np.full(2, -np.inf), u_max=np.full(2, np.inf))
    qp = OCPQP(problem)
    C = qp.constraint_jacobian(np.ones((1, 1, 1)), np.zeros((1, 1, 2)))
    block = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 3.0], [0.0, 3.0, 9.0]])  # rank-1 control block
    H = qp.hessian_matrix(problem, block[None], terminal=np.eye(1))
    q = np.array([0.0, 3.0, -1.0, 0.0])  # control part orthogonal to the range of that block
    data = QPData(qp, H.data, C.data, q, np.zeros(qp.n_eq), np.zeros(0), 0.0, np.zeros(0, bool))
    assert not active_set_solve(data, 25).solved


def test_after_an_unsettled_set_the_backend_gets_every_row_once_per_iteration():
    """The cart-pole recovery from the zero-control rollout: its first active sets do not settle.

    Every subproblem tries the active-set path; a QP whose set does not settle goes to the interior-point
    method, and none to the backend; without that method it goes to the backend with every bound row, once
    per iteration.
    """
    problem = cartpole(jacobians_only=True, x0=np.array([0.6, np.pi - 0.6, 0.0, 0.0]), horizon=40)
    U0 = np.zeros((problem.horizon, problem.nu))
    default = solve_sqp(problem, problem.rollout(U0), U0, SQPOptions(max_iterations=200))
    assert default.converged and not any(h.qp_solves for h in default.history)
    assert any(h.qp_status.startswith("interior point") for h in default.history)
    res = solve_sqp(problem, problem.rollout(U0), U0, SQPOptions(max_iterations=200, qp_solver=make_qp_solver(
        "default", interior_point_iterations=0)))
    assert res.converged
    backend = [h for h in res.history if h.qp_solves > 0]
    assert backend, "expected some QPs to go to the backend"
    n_bounds = OCPQP(problem).n_bounds
    assert all(h.qp_solves == 1 and h.qp_rows == n_bounds for h in backend)
    assert all(h.kkt_solves > 0 for h in res.history)  # the active-set path is tried on every subproblem


def test_an_unsettled_set_on_an_indefinite_qp_leaves_the_convex_candidates_on_the_active_set_path(monkeypatch):
    """The active-set method has no guarantee on an indefinite QP: when it does not settle there, the
    convex candidate after it (here Gauss-Newton) and the next subproblems still try it, and no QP goes
    to the backend. Forced: the method fails on every indefinite QP, and the inertia test on the
    dynamics alone fails (so neither the plain QP nor a convexified one may go to the backend)."""
    from quadrotor_lib.engine.solver.qp.convexification import ActiveSetInertia

    real_solve, real_positive = active_set.active_set_solve, ActiveSetInertia.positive
    failed = []

    def unsettled_when_indefinite(data, max_iterations):
        if np.linalg.eigvalsh(data.hessian_csc.toarray())[0] < -1e-9:
            failed.append(True)
            return QPSolution(QPStatus.NOT_SETTLED, "forced", active=np.zeros(data.qp.n_bounds, dtype=bool),
                              method="active-set", effort=QPEffort(kkt_solves=3))
        return real_solve(data, max_iterations)

    monkeypatch.setattr(active_set, "active_set_solve", unsettled_when_indefinite)
    monkeypatch.setattr(ActiveSetInertia, "positive", lambda self, delta=0.0: self.fixed.size > 0 and real_positive(
        self, delta))
    problem = cartpole(jacobians_only=True)
    U0 = np.zeros((problem.horizon, problem.nu))
    res = solve_sqp(problem, problem.rollout(U0), U0, SQPOptions(max_iterations=6))
    assert failed, "expected indefinite QPs in the first iterations"
    assert any(h.hessian_fallback for h in res.history)
    assert all(h.active_set and h.qp_solves == 0 for h in res.history)
