"""The QP-solver interface (quadrotor_lib.engine.solver.interface) and its methods: one contract, checkable by hand."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest
from solver_systems import TIGHT, backend_alone_and_default, double_integrator
from solver_systems import benchmark_systems as systems

from quadrotor_lib.engine.solver import OCPQP, QPData, QPSolution, QPSolver, QPStatus, SQPOptions, solve_sqp
from quadrotor_lib.engine.solver.active_set import ActiveSetSolver
from quadrotor_lib.engine.solver.cascade import QPCascade
from quadrotor_lib.engine.solver.faults import FaultCounter, RandomQPFailures, random_qp_failures, with_faults
from quadrotor_lib.engine.solver.interior_point import InteriorPointSolver
from quadrotor_lib.engine.solver.qpsolvers_backend import QpsolversSolver
from quadrotor_lib.engine.solver.registry import qp_solver_for


def _qp(u_max: float = 1.0, start: bool = False) -> QPData:
    """The first QP of the double integrator (convex, Gauss-Newton) with control bounds of ``u_max``."""
    problem = double_integrator(u_min=[-u_max], u_max=[u_max])
    qp = OCPQP(problem)
    N, nu = qp.N, qp.nu
    X = np.tile([1.0, 0.0], (N + 1, 1))
    U = np.zeros((N, nu))
    A, B = problem.dynamics_jacobians(X[:-1], U)
    H = qp.hessian_values(problem, problem.cost.stage_blocks())
    q = qp.pack(*problem.cost.gradient(X, U))
    b = -problem.dynamics_defects(X, U).ravel()
    gaps = qp.bound_gaps(qp.pack(X, U))
    working = np.ones(qp.n_bounds, dtype=bool) if start else np.zeros(qp.n_bounds, dtype=bool)
    return QPData(qp, H, qp.constraint_values(A, B), q, b, gaps, 0.0, working)


@pytest.mark.parametrize("u_max", [0.05, 1.0, 100.0], ids=["saturated", "some", "none"])
def test_every_method_gives_the_same_kkt_point(u_max):
    data = _qp(u_max)
    active = ActiveSetSolver(50).solve(data)  # from a cold start: more than the cascade's budget
    interior = InteriorPointSolver().solve(data)
    polished = QPCascade(ActiveSetSolver(1), InteriorPointSolver(), polish=True).solve(data)
    backend = QpsolversSolver("clarabel", TIGHT, adaptive_tolerance=False).solve(data)
    assert active.solved and interior.solved and polished.solved and backend.solved
    assert (active.method, interior.method, backend.method) == ("active-set", "interior-point", "clarabel")
    for sol in (active, polished):
        np.testing.assert_allclose(sol.step, backend.step, atol=1e-7)
        np.testing.assert_allclose(sol.lam, backend.lam, atol=1e-6)
    # the interior-point method stops at its tolerance (a weakly active row converges slowly), on the active set
    np.testing.assert_allclose(interior.step, backend.step, atol=1e-4)
    assert np.array_equal(interior.active, active.active)
    assert ("polished" in polished.reason) == (u_max < 100.0)  # no row near its bound: the first method settles
    # a KKT point: stationarity with the signed bound multipliers, dynamics met
    qp = data.qp
    for sol in (active, interior, polished, backend):
        residual = data.hessian_csc @ sol.step + data.gradient + data.jacobian_csc.T @ sol.lam.ravel()
        np.testing.assert_allclose(residual + qp.bound_multipliers(sol.z), 0.0, atol=1e-6)
        np.testing.assert_allclose(data.jacobian_csc @ sol.step, data.rhs, atol=1e-8)
    assert (active.rows > 0) == (u_max < 100.0)  # the rows at their bound: none when the bounds are far


def test_the_curvature_test_rejects_without_a_fallback():
    data = replace(_qp(), curvature_threshold=1e12)  # no step has that much curvature
    cascade = QPCascade(ActiveSetSolver(), QpsolversSolver())
    cascade.begin()
    sol = cascade.solve(data)
    assert sol.status is QPStatus.REJECTED and "curvature" in sol.reason and sol.solves == 0
    backend = QpsolversSolver().solve(data)
    assert backend.status is QPStatus.REJECTED and backend.solves == 1


class _Unsettled(QPSolver):
    name = "never"

    def __init__(self) -> None:
        self.calls = 0

    def solve(self, data: QPData) -> QPSolution:
        self.calls += 1
        return QPSolution(QPStatus.NOT_SETTLED, "never settles", active=data.working_set, kkt_solves=3)


def test_the_cascade_tries_the_first_method_on_every_qp():
    first = _Unsettled()
    cascade = QPCascade(first, QpsolversSolver())
    for k in range(4):
        cascade.begin()
        sol = cascade.solve(_qp())
        assert first.calls == k + 1  # no skipping after a failure
        assert sol.solved and sol.method == "clarabel" and sol.kkt_solves == 3


@pytest.mark.parametrize("fallback", [InteriorPointSolver(),
                                      QpsolversSolver("clarabel", TIGHT, adaptive_tolerance=False)],
                         ids=["interior-point", "clarabel"])
def test_from_the_fallbacks_active_set_the_active_set_method_settles_at_once(fallback):
    # the polish of a cascade, and the next QP of an SQP, start from the working set of the last solution:
    # after a fallback's solve, the active-set method needs one KKT solve where from a cold start it needs many
    data = _qp(0.05)
    cold = ActiveSetSolver(50).solve(data)
    other = fallback.solve(data)
    warm = ActiveSetSolver().solve(replace(data, working_set=other.active))
    assert cold.solved and warm.solved and cold.kkt_solves > ActiveSetSolver().max_iterations and warm.kkt_solves == 1
    np.testing.assert_allclose(warm.step, other.step, atol=1e-7)


def test_faults_wrap_any_solver_and_draw_once_per_solve():
    counter = FaultCounter(0.5, seed=4)
    faulty = RandomQPFailures(ActiveSetSolver(), counter)
    outcomes = [faulty.solve(_qp()).status for _ in range(40)]
    assert counter.calls == 40 and counter.injected == outcomes.count(QPStatus.FAILED)
    assert 10 < counter.injected < 30
    again = FaultCounter(0.5, seed=4)
    assert [RandomQPFailures(ActiveSetSolver(), again).solve(_qp()).status for _ in range(40)] == outcomes
    assert faulty.local_solver() is not None and faulty.global_solver().inner.__class__ is ActiveSetSolver
    with pytest.raises(ValueError, match="rate"):
        FaultCounter(1.5)


def test_random_qp_failures_reach_every_solve_inside_the_block_only():
    problem = double_integrator()
    assert with_faults(ActiveSetSolver()).__class__ is ActiveSetSolver
    with random_qp_failures(1.0, seed=0) as faults:
        assert solve_sqp(problem).status == "qp_failed"
        assert faults.calls >= 1 and faults.injected == faults.calls
    assert solve_sqp(problem).converged


def test_the_options_choose_the_solver_by_name():
    default = qp_solver_for(SQPOptions())
    assert isinstance(default, QPCascade) and default.first.name == "active-set" and default.polish
    interior, backend = default.fallback.first, default.fallback.fallback
    assert interior.name == "interior-point" and backend.name == "clarabel"
    assert backend.screening is None  # after the active set, the backend gets every row
    assert default.global_solver() is default.fallback  # a QP the active set did not settle: interior point first
    without = qp_solver_for(SQPOptions(interior_point_iterations=0))
    assert without.fallback.name == "clarabel" and without.global_solver() is without.fallback
    alone = qp_solver_for(SQPOptions(active_set_iterations=0, qp_solver="piqp", bound_screening=0.1))
    assert isinstance(alone, QpsolversSolver) and alone.name == "piqp" and alone.screening == 0.1


def test_clarabels_regularization_stays_two_orders_below_the_accuracy_asked():
    """Near the SQP's solution Clarabel is asked for 1e-2 of the KKT residual; its static regularization goes
    two orders below (between 1e-12 and its default 1e-8), and an option the user sets wins."""
    solver = QpsolversSolver("clarabel")
    far, near, end = (solver._kwargs(replace(_qp(), kkt_residual=k)) for k in (1.0, 1e-6, 1e-12))
    assert far["static_regularization_constant"] == 1e-8 and far["tol_feas"] == 1e-8
    assert near["static_regularization_constant"] == pytest.approx(1e-10) and near["tol_feas"] == pytest.approx(1e-8)
    assert end["static_regularization_constant"] == 1e-12 and end["tol_feas"] == 1e-10
    mine = QpsolversSolver("clarabel", {"static_regularization_constant": 1e-7})
    mine = mine._kwargs(replace(_qp(), kkt_residual=1e-6))
    assert mine["static_regularization_constant"] == 1e-7


def test_clarabel_alone_converges_where_its_default_regularization_stalled_the_sqp():
    """A cart-pole swing-up from a displaced, moving start with Clarabel alone: with the default regularization
    its QPs near the solution were only almost solved and the SQP stopped at its iteration limit."""
    problem = systems.cartpole(jacobians_only=True, x0=np.array([-0.3, 0.5, 0.0, 1.0]))
    alone, default = backend_alone_and_default(problem, 300)
    assert alone.converged, alone.message
    assert alone.cost == pytest.approx(default.cost, rel=1e-9)


def test_screening_solves_again_with_every_row_when_a_step_crosses_a_left_out_row():
    data = _qp(0.05)
    screened = QpsolversSolver(screening=1e-12)  # no row is near its bound at the start: all left out
    screened.begin()
    sol = screened.solve(data)
    full = QpsolversSolver().solve(data)
    assert sol.solved and sol.crossed.any() and sol.solves == 2 and sol.rows == data.qp.n_bounds
    np.testing.assert_allclose(sol.step, full.step, atol=1e-6)


@pytest.mark.parametrize("failure", [QPStatus.FAILED, QPStatus.INFEASIBLE, QPStatus.REJECTED])
def test_a_screened_qp_the_backend_does_not_solve_is_solved_again_with_every_row(monkeypatch, failure):
    """A failed screened QP goes again to the backend with every row; an infeasible one does not (the full
    QP has more rows), nor a rejected one (the same Hessian would be rejected again)."""
    data = _qp(0.05)
    screened = QpsolversSolver(screening=1e-12)
    every_row = screened._solve_rows

    def flaky(d, rows, kwargs):
        if rows.size < d.qp.n_bounds:
            return QPSolution(failure, "MaxIterations", rows=rows.size, solves=1)
        return every_row(d, rows, kwargs)

    monkeypatch.setattr(screened, "_solve_rows", flaky)
    screened.begin()
    sol = screened.solve(data)
    if failure is QPStatus.FAILED:
        assert sol.solved and sol.solves == 2 and sol.rows == data.qp.n_bounds and sol.crossed is None
    else:
        assert sol.status is failure and sol.solves == 1


def test_the_every_row_solve_after_a_screened_one_gets_what_is_left_of_the_time_limit(monkeypatch):
    data = replace(_qp(0.05), time_limit=0.5)
    screened = QpsolversSolver(screening=1e-12)
    every_row, limits = screened._solve_rows, []

    def slow(d, rows, kwargs):
        limits.append(kwargs["time_limit"])
        if rows.size < d.qp.n_bounds:
            time.sleep(0.1)
            return QPSolution(QPStatus.FAILED, "MaxIterations", rows=rows.size, solves=1)
        return every_row(d, rows, kwargs)

    monkeypatch.setattr(screened, "_solve_rows", slow)
    screened.begin()
    assert screened.solve(data).solved
    assert limits[0] == 0.5 and limits[1] <= 0.4
    data = replace(data, time_limit=0.05)  # the screened solve spent it all: no second solve
    limits.clear()
    screened.begin()
    assert screened.solve(data).status is QPStatus.FAILED and len(limits) == 1


@pytest.mark.parametrize("build", [systems.acrobot, systems.unicycle], ids=["acrobot", "unicycle"])
def test_complex_step_jacobians_match_central_differences(build):
    problem = build()
    rng = np.random.default_rng(0)
    X, U = rng.normal(size=(6, problem.nx)), rng.normal(size=(6, problem.nu))
    A, B = problem.dynamics_jacobians(X, U)
    h = 1e-6
    for j in range(problem.nx):
        e = h * np.eye(problem.nx)[j]
        np.testing.assert_allclose(A[:, :, j], (problem.dynamics(X + e, U) - problem.dynamics(X - e, U)) / (2 * h),
                                   atol=1e-7)
    for j in range(problem.nu):
        e = h * np.eye(problem.nu)[j]
        np.testing.assert_allclose(B[:, :, j], (problem.dynamics(X, U + e) - problem.dynamics(X, U - e)) / (2 * h),
                                   atol=1e-7)


@pytest.mark.parametrize("build", [systems.acrobot, systems.unicycle], ids=["acrobot", "unicycle"])
def test_systems_nobody_tuned_on_reach_ipopts_optimum(build):
    pytest.importorskip("casadi")
    from reference_solvers import IpoptOCP

    problem = build()
    U0 = np.zeros((problem.horizon, problem.nu))
    X0 = problem.rollout(U0)
    ours = solve_sqp(problem, X0, U0, SQPOptions(max_iterations=500))
    ref = IpoptOCP(problem, systems.casadi_dynamics(problem.name), tol=1e-8).solve(
        problem.x0, problem.x_ref, problem.u_ref, X0, U0)
    assert ours.converged and ref.success
    assert ours.cost == pytest.approx(ref.cost, rel=1e-7)
    np.testing.assert_allclose(ours.controls, ref.controls, atol=1e-3 * np.abs(problem.u_max).max())


def test_the_result_says_whether_its_iterate_is_in_the_history():
    problem = double_integrator()
    solved = solve_sqp(problem)
    assert solved.converged and solved.final_iterate_is_new  # the last step was taken
    with random_qp_failures(1.0, seed=1):
        failed = solve_sqp(problem)
    assert failed.status == "qp_failed" and not failed.final_iterate_is_new  # the iterate the QP was built on


def test_a_fault_on_an_indefinite_qp_is_a_status_not_a_crash():
    """An injected failure of the local (active-set) solve of an indefinite QP leaves no set to correct on."""
    problem = systems.cartpole()  # hand-written Hessian: indefinite Lagrangian blocks
    U0 = np.zeros((problem.horizon, problem.nu))
    for seed in range(3):
        with random_qp_failures(0.3, seed=seed):
            result = solve_sqp(problem, problem.rollout(U0), U0, SQPOptions(hessian="exact", max_iterations=30))
        assert result.status in ("qp_failed", "max_iterations", "converged", "acceptable"), result.message


def test_a_reused_qp_checks_the_callbacks_again_for_another_hessian():
    from quadrotor_lib.engine.solver import InvalidInputError

    problem = systems.cartpole()
    qp = OCPQP(problem)
    assert solve_sqp(problem, options=SQPOptions(hessian="gauss-newton", max_iterations=2), qp=qp).iterations == 2
    bad = systems.cartpole(dynamics_hessian=lambda X, U, L: np.zeros((len(X), 2, 2)))
    with pytest.raises(InvalidInputError, match="dynamics_hessian"):
        solve_sqp(bad, options=SQPOptions(hessian="exact"), qp=qp)
