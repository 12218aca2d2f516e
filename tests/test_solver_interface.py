"""The QP-solver interface (quadrotor_lib.engine.solver.qp.interface) and its methods: one contract, checked by hand."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from solver_systems import TIGHT, backend_alone_and_default, double_integrator
from solver_systems import benchmark_systems as systems

from quadrotor_lib.engine.solver import (
    OCPQP,
    QPData,
    QPEffort,
    QPSolution,
    QPSolver,
    QPStatus,
    SQPOptions,
    make_qp_solver,
    solve_sqp,
)
from quadrotor_lib.engine.solver.qp.active_set import ActiveSetSolver
from quadrotor_lib.engine.solver.qp.cascade import QPCascade
from quadrotor_lib.engine.solver.qp.faults import FaultCounter, RandomQPFailures, random_qp_failures, with_faults
from quadrotor_lib.engine.solver.qp.interior_point import InteriorPointSolver
from quadrotor_lib.engine.solver.qp.qpsolvers_backend import QpsolversSolver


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
    sol = cascade.solve(data)
    assert sol.status is QPStatus.REJECTED and "curvature" in sol.reason and sol.effort.solves == 0
    backend = QpsolversSolver().solve(data)
    assert backend.status is QPStatus.REJECTED and backend.effort.solves == 1


class _Counting(QPSolver):
    """``inner``, counting its solves."""

    def __init__(self, inner: QPSolver) -> None:
        self.inner, self.name, self.finds_kkt_points, self.calls = inner, inner.name, inner.finds_kkt_points, 0

    def solve(self, data: QPData) -> QPSolution:
        self.calls += 1
        return self.inner.solve(data)


class _Unsettled(QPSolver):
    name = "never"

    def __init__(self) -> None:
        self.calls = 0

    def solve(self, data: QPData) -> QPSolution:
        self.calls += 1
        return QPSolution(QPStatus.NOT_SETTLED, "never settles", active=data.working_set,
                          effort=QPEffort(kkt_solves=3))


def test_the_cascade_tries_the_first_method_on_every_qp():
    first = _Unsettled()
    cascade = QPCascade(first, QpsolversSolver())
    for k in range(4):
        sol = cascade.solve(_qp())
        assert first.calls == k + 1  # no skipping after a failure
        assert sol.solved and sol.method == "clarabel" and sol.effort.kkt_solves == 3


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
    assert cold.solved and warm.solved and warm.effort.kkt_solves == 1
    assert cold.effort.kkt_solves > ActiveSetSolver().max_iterations
    np.testing.assert_allclose(warm.step, other.step, atol=1e-7)


def test_faults_wrap_any_solver_and_draw_once_per_solve():
    counter = FaultCounter(0.5, seed=4)
    faulty = RandomQPFailures(ActiveSetSolver(), counter)
    outcomes = [faulty.solve(_qp()).status for _ in range(40)]
    assert counter.calls == 40 and counter.injected == outcomes.count(QPStatus.FAILED)
    assert 10 < counter.injected < 30
    again = FaultCounter(0.5, seed=4)
    assert [RandomQPFailures(ActiveSetSolver(), again).solve(_qp()).status for _ in range(40)] == outcomes
    assert faulty.finds_kkt_points and not RandomQPFailures(QpsolversSolver(), counter).finds_kkt_points
    with pytest.raises(ValueError, match="rate"):
        FaultCounter(1.5)


def test_random_qp_failures_reach_every_solve_inside_the_block_only():
    problem = double_integrator()
    assert with_faults(ActiveSetSolver()).__class__ is ActiveSetSolver
    with random_qp_failures(1.0, seed=0) as faults:
        assert solve_sqp(problem).status == "qp_failed"
        assert faults.calls >= 1 and faults.injected == faults.calls
    assert solve_sqp(problem).converged


def test_the_registry_builds_the_default_cascade_and_its_variants():
    default = make_qp_solver("default")
    assert isinstance(default, QPCascade) and default.first.name == "active-set" and default.polish
    interior, backend = default.fallback.first, default.fallback.fallback
    assert interior.name == "interior-point" and backend.name == "clarabel"
    without = make_qp_solver("default", interior_point_iterations=0, backend="piqp")
    assert isinstance(without.fallback, QpsolversSolver) and without.fallback.name == "piqp"
    alone = make_qp_solver("piqp")
    assert isinstance(alone, QpsolversSolver) and alone.name == "piqp"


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


def test_an_indefinite_qp_goes_only_to_the_method_that_finds_kkt_points():
    first, data = _Unsettled(), _qp()
    cascade = QPCascade(first, QpsolversSolver())
    assert not cascade.finds_kkt_points  # neither _Unsettled nor a backend states it
    kkt_first = QPCascade(ActiveSetSolver(), QPCascade(InteriorPointSolver(), QpsolversSolver()), polish=True)
    assert kkt_first.finds_kkt_points
    sol = kkt_first.solve(replace(data, indefinite=True))
    assert sol.method == "active-set" and sol.effort.solves == 0


def test_after_the_local_method_had_its_turn_the_cascade_neither_retries_nor_polishes_with_it():
    counted = _Counting(ActiveSetSolver())
    cascade = QPCascade(counted, QPCascade(InteriorPointSolver(), QpsolversSolver()), polish=True)
    sol = cascade.solve(replace(_qp(0.05), local_tried=True))
    assert sol.solved and sol.method == "interior-point" and counted.calls == 0
    cascade.solve(_qp(0.05))
    assert counted.calls >= 1


def test_qp_solutions_are_frozen_and_efforts_add_up():
    sol = QpsolversSolver().solve(_qp())
    with pytest.raises(AttributeError):
        sol.status = QPStatus.FAILED
    total = sol.after(sol)
    assert total.effort.solves == 2 and total.effort.time == pytest.approx(2 * sol.effort.time)
    assert QPEffort(1, 2, 0.5) + QPEffort(3, 4, 0.25) == QPEffort(4, 6, 0.75)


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
