"""The interior-point method on the Riccati recursion (quadrotor_lib.engine.solver.qp.interior_point) against Clarabel.

The QPs: those the SQP hands to the fallback on the cart-pole recovery and the unicycle lane change
(cold starts, state bounds active on many knots) and those of the Bonus MPC under 2.5x pushes (soft
altitude rows); the reference is Clarabel with tight tolerances.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from solver_systems import TIGHT, double_integrator

from quadrotor_lib.course.disturbance import PushModel
from quadrotor_lib.course.mpc import MPCController
from quadrotor_lib.course.simulator import fly
from quadrotor_lib.engine import examples
from quadrotor_lib.engine.ocp import OptimalControlProblem
from quadrotor_lib.engine.solver import OCPQP, SQPOptions, make_qp_solver, solve_sqp
from quadrotor_lib.engine.solver.qp import QPStatus
from quadrotor_lib.engine.solver.qp.active_set import ActiveSetSolver
from quadrotor_lib.engine.solver.qp.cascade import QPCascade
from quadrotor_lib.engine.solver.qp.interface import QPData
from quadrotor_lib.engine.solver.qp.interior_point import InteriorPointSolver
from quadrotor_lib.engine.solver.qp.qpsolvers_backend import QpsolversSolver


def _fallback_qps(run) -> list[QPData]:
    """The QPs the active-set method hands on in ``run()`` (captured at the interior-point method)."""
    captured = []
    real = InteriorPointSolver.solve

    def spy(self, data):
        captured.append(data)
        return real(self, data)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(InteriorPointSolver, "solve", spy)
        run()
    return captured


def _sqp_run(problem):
    U0 = np.zeros((problem.horizon, problem.nu))
    return lambda: solve_sqp(problem, problem.rollout(U0), U0, SQPOptions(max_iterations=200))


def _bonus_run(bonus_plan):
    return lambda: fly(np.zeros(6), MPCController(bonus_plan, min_altitude=0.0), 120,
                       pushes=PushModel.course().scaled(2.5), seed=4)


@pytest.fixture(scope="module", params=["recovery", "unicycle", "bonus"])
def hard_qps(request):
    if request.param == "bonus":
        qps = _fallback_qps(_bonus_run(request.getfixturevalue("bonus_plan")))
    else:
        problem = (examples.cartpole(jacobians_only=True, x0=np.array([0.6, np.pi - 0.6, 0.0, 0.0]), horizon=40)
                   if request.param == "recovery" else examples.unicycle())
        qps = _fallback_qps(_sqp_run(problem))
    # the QPs whose solution has active rows (the rows matter; a QP handed on from a poor working set may have
    # none), told by the reference solver
    reference = QpsolversSolver("clarabel", TIGHT, adaptive_tolerance=False)
    qps = [data for data in qps if (reference.solve(data).z > 1e-8).any()]
    assert qps, "expected QPs the active-set method does not settle"
    return qps[:6]


def _objective(data: QPData, step: np.ndarray, slack: np.ndarray) -> float:
    return float(0.5 * step @ (data.hessian_csc @ step) + data.gradient @ step + data.soft_price * slack.sum())


def test_interior_point_solution_is_the_qp_solution(hard_qps):
    for data in hard_qps:
        data = replace(data, curvature_threshold=None)
        sol = InteriorPointSolver().solve(data)
        ref = QpsolversSolver("clarabel", TIGHT, adaptive_tolerance=False).solve(data)
        assert sol.solved and ref.solved, sol.reason
        qp, d = data.qp, sol.step
        scale = 1.0 + np.abs(ref.step).max()
        ref_value = _objective(data, ref.step, ref.slack)
        # the optimum to the method's tolerance (the primal solution of a degenerate QP may be nearly flat)
        assert _objective(data, d, sol.slack) == pytest.approx(ref_value, rel=1e-7, abs=1e-8)
        assert np.abs(data.jacobian_csc @ d - data.rhs).max() <= 1e-9 * (1.0 + np.abs(data.rhs).max())
        excess = qp.bound_sign * d[qp.bound_var] - data.gaps
        assert excess[~qp.bound_soft].max(initial=-1.0) <= 1e-8 * scale
        if qp.bound_soft.any():
            assert sol.slack.min() >= 0.0 and np.all(excess[qp.bound_soft] <= sol.slack + 1e-8 * scale)
        assert sol.z.min() >= 0.0 and sol.z[qp.bound_soft].max(initial=0.0) <= data.soft_price
        # a KKT point: stationarity with the multipliers it returns
        lam = sol.lam.ravel()
        stationarity = data.hessian_csc @ d + data.gradient + data.jacobian_csc.T @ lam + qp.bound_multipliers(sol.z)
        assert np.abs(stationarity).max() <= 1e-7 * (1.0 + np.abs(data.gradient).max() + np.abs(lam).max())
        assert 0 < sol.effort.kkt_solves <= 50 and sol.method == "interior-point"


def test_the_active_set_method_polishes_the_interior_point_solution(hard_qps):
    """From the interior-point solution's active rows the active-set method settles (within the two solves it is
    given) on the optimum, on all but at most one of the QPs."""
    cascade = QPCascade(ActiveSetSolver(2), InteriorPointSolver(), polish=True)  # too few to settle from cold
    polished = 0
    for data in hard_qps:
        data = replace(data, curvature_threshold=None, working_set=np.zeros_like(data.working_set))
        sol = cascade.solve(data)
        ref = QpsolversSolver("clarabel", TIGHT, adaptive_tolerance=False).solve(data)
        assert sol.solved and sol.method == "interior-point"
        if "polished" in sol.reason:
            polished += 1
            value = _objective(data, ref.step, ref.slack)
            assert _objective(data, sol.step, sol.slack) == pytest.approx(value, rel=1e-8, abs=1e-9)
    assert polished >= len(hard_qps) - 1


def test_interior_point_iterations_do_not_grow_with_the_active_rows(hard_qps):
    """One factorization per iteration, however many rows are active: the count stays near that of the same QP
    with every bound moved far away (no row active)."""
    for data in hard_qps:
        sol = InteriorPointSolver().solve(data)
        free = InteriorPointSolver().solve(replace(data, gaps=data.gaps + 1e3 * (1.0 + data.qp.bound_scale)))
        assert sol.solved and free.solved and sol.active.sum() > 0 and not free.active.any()
        assert sol.effort.kkt_solves <= free.effort.kkt_solves + 25


def test_a_qp_without_bound_rows_takes_one_newton_step():
    problem = double_integrator(u_min=[-np.inf], u_max=[np.inf])
    qp = OCPQP(problem)
    assert qp.n_bounds == 0
    N, nx = qp.N, qp.nx
    A = np.broadcast_to(np.array([[1.0, 0.1], [0.0, 1.0]]), (N, nx, nx))
    B = np.broadcast_to(np.array([[0.0], [0.1]]), (N, nx, 1))
    H = qp.hessian_values(problem, np.tile(np.eye(nx + 1), (N, 1, 1)))
    rhs = np.zeros(qp.n_eq)
    rhs[:nx] = [1.0, -0.5]
    data = QPData(qp, H, qp.constraint_values(A, B), np.ones(qp.n_w), rhs, np.zeros(0), 0.0, np.zeros(0, bool))
    sol = InteriorPointSolver().solve(data)
    assert sol.solved and sol.effort.kkt_solves == 1
    ref = QpsolversSolver("clarabel", TIGHT, adaptive_tolerance=False).solve(data)
    np.testing.assert_allclose(sol.step, ref.step, atol=1e-8)


def test_soft_rows_without_a_price_are_refused_not_raised(hard_qps):
    soft = [d for d in hard_qps if d.qp.bound_soft.any()]
    for data in soft[:1]:
        sol = InteriorPointSolver().solve(replace(data, soft_price=0.0))
        assert sol.status is QPStatus.FAILED and "price" in sol.reason


def test_an_infeasible_qp_is_not_solved_and_does_not_raise():
    problem = double_integrator()
    qp = OCPQP(problem)
    N, nx = qp.N, qp.nx
    A = np.broadcast_to(np.array([[1.0, 0.1], [0.0, 1.0]]), (N, nx, nx))
    B = np.broadcast_to(np.array([[0.0], [0.1]]), (N, nx, 1))
    H = qp.hessian_values(problem, np.tile(np.eye(nx + 1), (N, 1, 1)))
    gaps = np.full(qp.n_bounds, -1.0)  # upper and lower rows alike: sign d <= -1 on both sides, no d satisfies both
    data = QPData(qp, H, qp.constraint_values(A, B), np.zeros(qp.n_w), np.zeros(qp.n_eq), gaps, 0.0,
                  np.zeros(qp.n_bounds, dtype=bool))
    sol = InteriorPointSolver(max_iterations=30).solve(data)
    assert sol.status in (QPStatus.NOT_SETTLED, QPStatus.FAILED) and sol.step is None


def test_an_infeasible_qp_whose_multipliers_overflow_does_not_raise():
    """One stage, nx = nu = 1: u_0 >= 0.477 and x_1 >= -1.407 while x_1 = -0.978 - 0.9885 u_0 (a review's random
    case). The multipliers grow to about 1e307, t/z rounds to 0 and W = 1/(t/z) is infinite: the method stops with
    a status (the singular KKT matrix), it does not raise, and the default cascade hands the QP on."""
    a, b = 0.923763875019285, -0.9885391594556918
    problem = OptimalControlProblem(
        horizon=1, x0=np.zeros(1), dynamics=lambda X, U: a * X + b * U,
        dynamics_jacobians=lambda X, U: (np.full((len(X), 1, 1), a), np.full((len(X), 1, 1), b)),
        Q=np.eye(1), R=np.eye(1), Q_terminal=np.eye(1), x_ref=np.zeros(1), u_ref=np.zeros(1),
        u_min=[0.0], u_max=[np.inf], x_min=[-10.0])
    qp = OCPQP(problem)
    H = np.array([[0.00236692587052123, -0.00090911160329628], [-0.00090911160329628, 0.00202116268779783]])
    base = np.array([-0.5182641279855074, 1.4201643722457762, -1.4703751098672417, -0.49911912172303297,
                     -0.4180851156629708])  # KKT order
    data = QPData(qp, np.concatenate([H.T.ravel(), [4.142055993710865]]),
                  qp.constraint_values(np.full((1, 1, 1), a), np.full((1, 1, 1), b)), -base[qp.kkt.pos_w],
                  base[qp.kkt.pos_lam], np.array([-0.47723711283046905, 1.4070736343277144]), 0.0,
                  np.zeros(qp.n_bounds, dtype=bool))
    sol = InteriorPointSolver().solve(data)
    assert sol.status in (QPStatus.NOT_SETTLED, QPStatus.FAILED) and sol.step is None
    assert make_qp_solver("default").solve(data).status is QPStatus.INFEASIBLE  # Clarabel's verdict


def test_sqp_with_and_without_the_interior_point_method_agree():
    """The unicycle lane change (state bounds active on many knots): the same optimum either way."""
    problem = examples.unicycle()
    U0 = np.zeros((problem.horizon, problem.nu))
    with_ipm = solve_sqp(problem, problem.rollout(U0), U0, SQPOptions(max_iterations=200))
    without = solve_sqp(problem, problem.rollout(U0), U0, SQPOptions(max_iterations=200, qp_solver=make_qp_solver(
        "default", interior_point_iterations=0)))
    assert with_ipm.converged and without.converged
    assert not any(h.qp_solves for h in with_ipm.history)  # no QP left for Clarabel
    assert with_ipm.cost == pytest.approx(without.cost, rel=1e-8)
    np.testing.assert_allclose(with_ipm.controls, without.controls, rtol=0, atol=1e-5)


def test_load_kernels_compiles_every_signature_the_solves_use(bonus_plan):
    """After ``load_kernels`` (which a controller calls at construction) no solve compiles a kernel again:
    a disturbed MPC run with soft rows and an SQP solve through the interior-point method add no signature."""
    from quadrotor_lib.engine.solver.qp import active_set_steps as steps
    from quadrotor_lib.engine.solver.qp import convexification, load_kernels, riccati
    from quadrotor_lib.engine.solver.qp import interior_point as ip

    load_kernels()
    # the kernels called from Python
    entries = [ip._mehrotra, steps.iterate, riccati.factor, convexification._pivot_signs]
    kernels = [getattr(riccati, name) for name in riccati.__all__] + entries
    before = [len(k.signatures) for k in kernels]
    assert all(len(k.signatures) >= 1 for k in entries)
    _bonus_run(bonus_plan)()
    _sqp_run(examples.unicycle())()
    assert [len(k.signatures) for k in kernels] == before


@pytest.fixture(scope="module")
def singular_qps(bonus_plan):
    """Bonus QPs handed on by the active-set method on which the interior-point method, asked for its tolerance
    alone, stops at a singular KKT matrix (the soft rows' barrier terms near the solution)."""
    # the SQP's own active-set budget (8 solves, not the MPC's 20) and the course-schedule tightening: the runs that
    # hand the most soft-row QPs on to the interior-point method
    engine_budget = SQPOptions(hessian="gauss-newton", max_iterations=20)
    qps = _fallback_qps(lambda: fly(np.zeros(6), MPCController(bonus_plan, min_altitude=0.0, pushes=PushModel.course(),
                                                               sqp_options=engine_budget), 250,
                                    pushes=PushModel.course(), seed=0))
    strict = InteriorPointSolver(acceptable_tol=0.0)
    found = [d for d in qps if "singular" in strict.solve(d).reason]
    assert found, "expected Bonus QPs whose KKT matrix turns singular before the tolerance"
    return found[:6]


def test_a_singular_kkt_matrix_near_the_solution_ends_with_the_acceptable_iterate(singular_qps):
    """Those QPs are solved to the acceptable tolerance (the optimum, the equality rows, the bounds), and the
    cascade's polish then gives the exact solution of their active set: none goes to the backend."""
    cascade = make_qp_solver("default")
    reference = QpsolversSolver("clarabel", TIGHT, adaptive_tolerance=False)
    for data in singular_qps:
        sol, ref = InteriorPointSolver().solve(data), reference.solve(data)
        assert sol.solved and "acceptable" in sol.reason and ref.solved
        assert _objective(data, sol.step, sol.slack) == pytest.approx(_objective(data, ref.step, ref.slack),
                                                                      rel=1e-7, abs=1e-8)
        assert np.abs(data.jacobian_csc @ sol.step - data.rhs).max() <= 1e-8 * (1.0 + np.abs(data.rhs).max())
        polished = cascade.solve(data)
        assert polished.solved and polished.effort.solves == 0 and "polished by active-set" in polished.reason
        np.testing.assert_allclose(polished.step, ref.step, rtol=0, atol=1e-6 * (1.0 + np.abs(ref.step).max()))
