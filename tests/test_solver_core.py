"""Tests of the generic SQP solver on small problems (not the quadrotor).

The systems live in ``solver_systems.py`` (double integrator) and ``quadrotor_lib/examples.py``
(pendulum, cart-pole):

* a linear double integrator (a convex QP once written as an OCP), and
* a damped pendulum swing-up (nonlinear, nx=2, nu=1), which shows the solver is generic.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp
from solver_systems import (
    DI_A,
    DI_B,
    DI_N,
    DI_Q,
    DI_QN,
    DI_R,
    DI_UMAX,
    PD_N,
    PD_UMAX,
    di_dynamics,
    di_jacobians,
    di_x_ref,
    di_zero_hessian,
    double_integrator,
    pendulum,
    pendulum_dynamics,
    pendulum_hessian,
    pendulum_jacobians,
)

from quadrotor_lib.course.looping import solve_looping
from quadrotor_lib.engine.ocp import OptimalControlProblem
from quadrotor_lib.engine.solver import (
    OCPQP,
    InvalidOptionError,
    SQPIteration,
    SQPOptions,
    SQPResult,
    make_qp_solver,
    solve_sqp,
)


def dense_double_integrator_qp():
    """The same OCP as one dense QP over z = [x_0, ..., x_N, u_0, ..., u_{N-1}]."""
    N, nx, nu = DI_N, 2, 1
    nX = (N + 1) * nx
    n = nX + N * nu
    x_ref = di_x_ref()
    P = np.zeros((n, n))
    q = np.zeros(n)
    for k in range(N + 1):
        W = DI_Q if k < N else DI_QN
        s = slice(k * nx, (k + 1) * nx)
        P[s, s] = 2 * W
        q[s] = -2 * W @ x_ref[k]
    for k in range(N):
        s = slice(nX + k * nu, nX + (k + 1) * nu)
        P[s, s] = 2 * DI_R
    Aeq = np.zeros(((N + 1) * nx, n))
    beq = np.zeros((N + 1) * nx)
    Aeq[:nx, :nx] = np.eye(nx)  # x_0 = 0
    for k in range(N):
        r = slice((k + 1) * nx, (k + 2) * nx)
        Aeq[r, (k + 1) * nx : (k + 2) * nx] = np.eye(nx)
        Aeq[r, k * nx : (k + 1) * nx] = -DI_A
        Aeq[r, nX + k * nu : nX + (k + 1) * nu] = -DI_B
    G = np.zeros((2 * N * nu, n))
    G[: N * nu, nX:] = np.eye(N * nu)
    G[N * nu :, nX:] = -np.eye(N * nu)
    h = np.full(2 * N * nu, DI_UMAX)
    problem = qpsolvers.Problem(sp.csc_matrix(P), q, sp.csc_matrix(G), h, sp.csc_matrix(Aeq), beq)
    # tight tolerances: the reference must be more accurate than the 1e-6 the tests ask
    solution = qpsolvers.solve_problem(problem, solver="clarabel", tol_gap_abs=1e-12, tol_gap_rel=1e-12,
                                       tol_feas=1e-12, tol_ktratio=1e-10)
    assert solution.found
    z = solution.x
    return z[:nX].reshape(N + 1, nx), z[nX:].reshape(N, nu), float(0.5 * z @ P @ z + q @ z)


@pytest.fixture(scope="module")
def dense_qp_solution():
    return dense_double_integrator_qp()


@pytest.fixture(scope="module")
def pendulum_solution():
    problem = pendulum()
    return problem, solve_sqp(problem)


def assert_feasible_optimum(problem: OptimalControlProblem, result: SQPResult, tol_defect=1e-8):
    defects = problem.dynamics_defects(result.states, result.controls)
    assert np.abs(defects).max() <= tol_defect
    lo, hi = problem.control_bounds()
    assert np.all(result.controls >= lo - 1e-9) and np.all(result.controls <= hi + 1e-9)
    assert result.primal_infeasibility <= tol_defect


# --------------------------------------------------------------------------- the test systems themselves


@pytest.mark.parametrize(("jac", "hess"), [(di_jacobians, di_zero_hessian), (pendulum_jacobians, pendulum_hessian)])
def test_test_systems_derivatives(jac, hess):
    """Sanity check of the derivatives written in this file, by central differences."""
    dyn = di_dynamics if jac is di_jacobians else pendulum_dynamics
    rng = np.random.default_rng(0)
    X, U, L = rng.normal(size=(6, 2)), rng.normal(size=(6, 1)), rng.normal(size=(6, 2))
    A, B = jac(X, U)
    h = 1e-6
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        np.testing.assert_allclose(A[:, :, j], (dyn(X + e, U) - dyn(X - e, U)) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(B[:, :, 0], (dyn(X, U + h) - dyn(X, U - h)) / (2 * h), atol=1e-8)

    def grad(Xp, Up):
        Ap, Bp = jac(Xp, Up)
        return np.concatenate([np.einsum("kij,ki->kj", Ap, L), np.einsum("kij,ki->kj", Bp, L)], axis=1)

    H = hess(X, U, L)
    for j in range(3):
        dx, du = np.zeros(2), np.zeros(1)
        if j < 2:
            dx[j] = h
        else:
            du[0] = h
        np.testing.assert_allclose(H[:, :, j], (grad(X + dx, U + du) - grad(X - dx, U - du)) / (2 * h), atol=1e-8)


# --------------------------------------------------------------------------- convex QP: one iteration


@pytest.mark.parametrize("hessian", ["gauss-newton", "exact"])
def test_convex_ocp_solved_in_one_iteration(hessian, dense_qp_solution):
    problem = double_integrator()
    X_ref, U_ref, qp_cost = dense_qp_solution
    # with every bound row in the QP the first QP is the whole convex problem
    result = solve_sqp(problem, options=SQPOptions(hessian=hessian))
    assert result.converged, result.message
    assert result.status == "converged"
    assert result.iterations == 1
    np.testing.assert_allclose(result.controls, U_ref, atol=1e-6)
    np.testing.assert_allclose(result.states, X_ref, atol=1e-6)
    # the bounds are really active: a good part of the controls is saturated
    assert np.sum(np.abs(np.abs(U_ref[:, 0]) - DI_UMAX) < 1e-6) >= 5
    # same objective (the dense QP drops the constant term of the tracking cost)
    constant = sum(float(r @ DI_Q @ r) for r in di_x_ref()[:-1]) + float(di_x_ref()[-1] @ DI_QN @ di_x_ref()[-1])
    assert result.cost == pytest.approx(qp_cost + constant, rel=1e-8)


def test_convex_ocp_with_default_options(dense_qp_solution):
    _, U_ref, _ = dense_qp_solution
    result = solve_sqp(double_integrator())
    assert result.converged, result.message
    # bound screening leaves the far bounds out of the first QP, re-solving it with the rows
    # the step crosses; the first QP is solved loosely (adaptive tolerance): a few iterations
    assert result.iterations <= 3
    # converged means stationarity <= 1e-6; with R = 0.05 that pins the controls to ~1e-5
    np.testing.assert_allclose(result.controls, U_ref, atol=1e-4)
    assert result.stationarity <= 1e-6


def test_control_bound_multiplier_signs(dense_qp_solution):
    _, U_ref, _ = dense_qp_solution
    result = solve_sqp(double_integrator())
    mult = result.control_bound_multipliers[:, 0]
    at_upper = U_ref[:, 0] > DI_UMAX - 1e-6
    at_lower = U_ref[:, 0] < -DI_UMAX + 1e-6
    assert at_upper.any() and at_lower.any()
    # documented convention: positive at an active upper bound, negative at a lower one
    assert np.all(mult[at_upper] > 0) and np.all(mult[at_lower] < 0)
    clearly_inactive = np.abs(U_ref[:, 0]) < DI_UMAX - 1e-3
    assert clearly_inactive.any()
    assert np.abs(mult[clearly_inactive]).max() < 1e-4  # interior-point complementarity


# --------------------------------------------------------------------------- nonlinear: pendulum swing-up


def test_pendulum_swing_up_converges(pendulum_solution):
    problem, result = pendulum_solution
    assert (problem.nx, problem.nu) == (2, 1)
    assert result.converged, result.message
    assert_feasible_optimum(problem, result)
    assert abs(result.states[-1, 0] - np.pi) < 0.01
    assert abs(result.states[-1, 1]) < 0.01
    assert result.states.shape == (PD_N + 1, 2) and result.controls.shape == (PD_N, 1)
    # the torque bound matters: the swing-up saturates (it has to pump)
    assert np.abs(result.controls).max() > PD_UMAX - 1e-6
    assert result.cost == pytest.approx(problem.objective(result.states, result.controls), rel=1e-14)


def test_pendulum_costates_satisfy_adjoint_equations(pendulum_solution):
    """Independent first-order check at the returned point with the returned multipliers."""
    problem, result = pendulum_solution
    X, U, lam = result.states, result.controls, result.costates
    A, B = pendulum_jacobians(X[:-1], U)
    Q, R, QN = problem.Q, problem.R, problem.Q_terminal
    dx = X - problem.x_ref
    du = U - problem.u_ref
    # d/dx_k (k = 1..N-1): 2 Q dx_k + lam_k - A_k^T lam_{k+1} = 0 (states unbounded)
    res_x = 2 * dx[1:-1] @ Q + lam[1:-1] - np.einsum("kij,ki->kj", A[1:], lam[2:])
    # d/dx_N: 2 QN dx_N + lam_N = 0
    res_N = 2 * QN @ dx[-1] + lam[-1]
    # d/du_k: 2 R du_k - B_k^T lam_{k+1} + mu_k = 0 with the signed bound multiplier mu
    res_u = 2 * du @ R - np.einsum("kij,ki->kj", B, lam[1:]) + result.control_bound_multipliers
    scale = 1.0 + np.abs(lam).max()
    assert np.abs(res_x).max() <= 1e-5 * scale
    assert np.abs(res_N).max() <= 1e-5 * scale
    assert np.abs(res_u).max() <= 1e-5 * scale


def test_pendulum_gauss_newton_reaches_same_optimum(pendulum_solution):
    problem, exact = pendulum_solution
    gn = solve_sqp(problem, options=SQPOptions(hessian="gauss-newton"))
    assert gn.converged, gn.message
    assert_feasible_optimum(problem, gn)
    assert gn.cost == pytest.approx(exact.cost, rel=1e-8)
    np.testing.assert_allclose(gn.states, exact.states, atol=1e-4)


def test_pendulum_from_a_far_off_guess():
    problem = pendulum()
    # a guess that swings the wrong way (to -pi) under full negative torque, and whose
    # states are not the rollout of its controls
    x_guess = np.column_stack([np.linspace(0.0, -np.pi, PD_N + 1), np.zeros(PD_N + 1)])
    u_guess = np.full((PD_N, 1), -PD_UMAX)
    result = solve_sqp(problem, x_guess, u_guess)
    assert result.converged, result.message
    assert_feasible_optimum(problem, result)
    assert np.cos(result.states[-1, 0]) < -0.999  # upright
    steps = result.history_array("step_length")
    assert steps.min() < 1.0  # the line search did backtrack on the way
    assert steps[-1] == 1.0  # and full steps are taken at the end
    assert result.history[0].primal_infeasibility > 0.1


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_pendulum_from_random_guesses(seed):
    problem = pendulum()
    rng = np.random.default_rng(seed)
    x_guess = rng.normal(0.0, 3.0, (PD_N + 1, 2))
    u_guess = rng.uniform(-PD_UMAX, PD_UMAX, (PD_N, 1))
    result = solve_sqp(problem, x_guess, u_guess)
    assert result.primal_infeasibility <= 1e-8
    assert result.converged, result.message


def test_line_search_off_takes_full_steps():
    problem = pendulum()
    result = solve_sqp(problem, options=SQPOptions(line_search=False, max_iterations=5))
    assert np.all(result.history_array("step_length") == 1.0)
    assert result.iterations == 5
    assert result.status == "max_iterations" and not result.converged


# --------------------------------------------------------------------------- looping: both Hessians


def test_both_hessians_reach_same_looping_optimum():
    exact = solve_looping(horizon=250, options=SQPOptions(hessian="exact"))
    gn = solve_looping(horizon=250, options=SQPOptions(hessian="gauss-newton"))
    assert exact.converged and gn.converged
    assert exact.cost == pytest.approx(gn.cost, rel=1e-9)
    np.testing.assert_allclose(exact.controls, gn.controls, atol=1e-6)
    np.testing.assert_allclose(exact.states, gn.states, atol=1e-6)
    assert exact.iterations < gn.iterations  # what the module docstring claims


# --------------------------------------------------------------------------- QP backends

# backend -> options the test passes to it. OSQP and ProxQP need tighter tolerances
# than qpsolvers' defaults for the SQP's own check of the QP equality residual (1e-6).
BACKEND_OPTIONS = {
    "osqp": {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iter": 100_000},
    "piqp": {},
    "proxqp": {"eps_abs": 1e-10},
}


@pytest.fixture(scope="module")
def small_looping_reference():
    return solve_looping(horizon=100)


@pytest.mark.parametrize("backend", sorted(BACKEND_OPTIONS))
def test_other_qp_backends_solve_the_looping(backend, small_looping_reference):
    if backend not in qpsolvers.available_solvers:
        pytest.skip(f"qpsolvers backend {backend!r} not installed")
    # the backend behind the structured methods (every QP to it: tests/test_solver_interface.py and the benchmarks)
    options = SQPOptions(qp_solver=make_qp_solver("default", backend=backend, backend_options=BACKEND_OPTIONS[backend]))
    result = solve_looping(horizon=100, options=options)
    assert result.qp_solver.endswith(backend)
    assert result.converged, result.message
    assert result.primal_infeasibility <= 1e-8
    assert result.cost == pytest.approx(small_looping_reference.cost, rel=1e-8)
    np.testing.assert_allclose(result.controls, small_looping_reference.controls, atol=1e-5)


@pytest.mark.parametrize("backend", ["osqp", "piqp"])
def test_other_qp_backends_solve_the_pendulum(backend, pendulum_solution):
    if backend not in qpsolvers.available_solvers:
        pytest.skip(f"qpsolvers backend {backend!r} not installed")
    problem, reference = pendulum_solution
    hessian = "gauss-newton" if backend == "osqp" else "exact"  # OSQP rejects the non-convex exact blocks
    solver = make_qp_solver("default", backend=backend, backend_options=BACKEND_OPTIONS[backend])
    options = SQPOptions(qp_solver=solver, hessian=hessian)
    result = solve_sqp(problem, options=options)
    assert result.converged, result.message
    assert_feasible_optimum(problem, result)
    assert result.cost == pytest.approx(reference.cost, rel=1e-8)


def test_unknown_qp_solver_raises_naming_it():
    with pytest.raises(ValueError, match="no_such_qp_solver"):
        SQPOptions(qp_solver="no_such_qp_solver")


def test_bad_sqp_options_raise():
    with pytest.raises(ValueError, match="hessian"):
        SQPOptions(hessian="newton")
    with pytest.raises(ValueError, match="max_iterations"):
        SQPOptions(max_iterations=0)
    with pytest.raises(ValueError, match="backtracking"):
        SQPOptions(backtracking=1.0)
    with pytest.raises(ValueError, match="tol_primal"):
        SQPOptions(tol_primal=0.0)
    with pytest.raises(ValueError, match="globalization"):
        SQPOptions(globalization="filtre")
    with pytest.raises(ValueError, match="damping_init"):
        SQPOptions(damping_init=-1.0)


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"x0": np.zeros(3)}, r"Q must have shape \(3, 3\)"),
        ({"x0": np.array([np.nan, 0.0])}, "x0 must be finite"),
        ({"x0": np.zeros((2, 1))}, "x0 must be a non-empty 1-D array"),
        ({"horizon": 0}, "horizon must be >= 1"),
        ({"u_min": [2.0], "u_max": [1.0]}, "u_min must be <= u_max"),
        ({"x_ref": np.zeros((DI_N, 2))}, r"x_ref must have shape \(31, 2\)"),
        ({"x_ref": np.full((DI_N + 1, 2), np.nan)}, "x_ref must be finite"),
        ({"u_ref": np.zeros((DI_N, 3))}, "u_ref must have shape"),
        ({"Q": np.array([[1.0, 0.0], [0.0, -1.0]])}, "Q must be positive semidefinite"),
        ({"R": np.array([[1.0, 0.5], [0.0, 1.0]])}, "R must be symmetric"),
        ({"x_min": np.full(2, 1.0)}, "x0 violates the hard state bounds"),
        ({"x_min": np.full(2, 1.0), "x_max": np.full(2, 0.0)}, "x_min must be <= x_max"),
        ({"state_bound_penalty": -1.0}, "state_bound_penalty"),
    ],
)
def test_bad_problem_raises_value_error(overrides, match):
    with pytest.raises(ValueError, match=match):
        double_integrator(**overrides)


def test_bad_problem_types_raise_type_error():
    with pytest.raises(TypeError, match="horizon"):
        double_integrator(horizon=2.5)
    with pytest.raises(TypeError, match="dynamics"):
        double_integrator(dynamics=None)


@pytest.mark.parametrize(
    ("x_guess", "u_guess", "match"),
    [
        (np.zeros((DI_N, 2)), None, r"x_guess must have shape \(31, 2\)"),
        (None, np.zeros((DI_N, 2)), r"u_guess must have shape \(30, 1\)"),
        (np.full((DI_N + 1, 2), np.nan), None, "x_guess and u_guess must be finite"),
        (None, np.full((DI_N, 1), np.inf), "finite"),
    ],
)
def test_bad_guess_raises_value_error(x_guess, u_guess, match):
    with pytest.raises(ValueError, match=match):
        solve_sqp(double_integrator(), x_guess, u_guess)


def test_exact_hessian_needs_dynamics_hessian():
    problem = double_integrator(dynamics_hessian=None)
    with pytest.raises(InvalidOptionError, match="dynamics_hessian"):
        solve_sqp(problem, options=SQPOptions(hessian="exact"))
    assert solve_sqp(problem, options=SQPOptions(hessian="gauss-newton")).converged
    # the default, hessian="auto", uses finite differences of the Jacobians instead
    result = solve_sqp(problem)
    assert result.converged and {h.hessian for h in result.history} == {"finite-difference"}


def test_bad_costate_guess_raises():
    with pytest.raises(ValueError, match="costate_guess"):
        solve_sqp(double_integrator(), costate_guess=np.zeros((3, 2)))


def test_wrong_argument_types_raise_type_error():
    with pytest.raises(TypeError, match="OptimalControlProblem"):
        solve_sqp("not a problem")
    with pytest.raises(TypeError, match="SQPOptions"):
        solve_sqp(double_integrator(), options={"max_iterations": 3})


# --------------------------------------------------------------------------- infeasible QP


@pytest.mark.parametrize("hessian", ["exact", "gauss-newton"])
def test_infeasible_qp_ends_without_exception(hessian):
    # p_1 = p_0 + dt v_0 + dt^2/2 u_0 <= 0.005 from rest at 0, but the bound asks p_1 >= 1;
    # x0 itself satisfies every bound, so the constructor accepts the problem
    x_min = np.full((DI_N + 1, 2), -np.inf)
    x_min[1, 0] = 1.0
    problem = double_integrator(x_min=x_min)
    result = solve_sqp(problem, options=SQPOptions(hessian=hessian))
    assert not result.converged
    assert result.status == "qp_infeasible", result.message
    assert "infeasible" in result.message.lower()
    # the elastic phase (solver/elastic.py) finds no point within the bounds and says so
    assert "no feasible point near" in result.message and result.elastic_penalty is not None
    assert result.iterations <= 10
    assert np.isnan(result.history[0].step_norm)  # the first QP, infeasible, gave no step
    assert result.states.shape == (DI_N + 1, 2) and np.all(np.isfinite(result.states))


def test_inconsistent_linearization_is_relaxed():
    """x_{k+1} = x_k + u_k^3 with x_k >= 0.5 from x_0 = 0: at u = 0.1 the linearized dynamics cannot
    reach the bound (B = 0.03), though the problem is feasible (u = 0.8). The QP asks for a share of
    the defects (Powell) instead of stopping as infeasible."""
    N = 3

    def hessian(X, U, L):
        H = np.zeros((len(X), 2, 2))
        H[:, 1, 1] = 6.0 * U[:, 0] * L[:, 0]
        return H

    x_min = np.full((N + 1, 1), -np.inf)
    x_min[1:, 0] = 0.5
    problem = OptimalControlProblem(
        horizon=N, x0=np.zeros(1), dynamics=lambda X, U: X + U**3,
        dynamics_jacobians=lambda X, U: (np.ones((len(X), 1, 1)), (3.0 * U**2)[:, :, None]),
        dynamics_hessian=hessian, Q=np.eye(1), R=np.eye(1), Q_terminal=np.eye(1), x_ref=np.zeros(1),
        u_ref=np.zeros(1), u_min=[-1.0], u_max=[1.0], x_min=x_min, x_max=np.full((N + 1, 1), np.inf))
    result = solve_sqp(problem, np.full((N + 1, 1), 0.6), np.full((N, 1), 0.1))
    assert result.converged, result.message
    np.testing.assert_allclose(result.states[1:, 0], 0.5, atol=1e-8)
    np.testing.assert_allclose(result.controls[0, 0], 0.5 ** (1 / 3), atol=1e-8)
    first = result.history[0]
    assert first.relaxation < 1.0 and first.qp_solves >= 2  # the inconsistent QP and a relaxed one, both counted
    # an iterate a rounding error outside a bound (as a step onto the bound can land) is relaxed too
    x_guess = np.full((N + 1, 1), 0.6)
    x_guess[3, 0] = 0.5 - 1e-16
    assert solve_sqp(problem, x_guess, np.full((N, 1), 0.1)).converged


@pytest.mark.parametrize("hessian", ["exact", "gauss-newton"])
def test_filter_and_merit_reach_the_same_optimum(hessian, pendulum_solution):
    merit = solve_sqp(pendulum(), options=SQPOptions(hessian=hessian, globalization="merit", max_iterations=300))
    assert merit.converged, merit.message
    np.testing.assert_allclose(merit.controls, pendulum_solution[1].controls, atol=1e-5)


def test_filter_rejects_dominated_trials():
    from quadrotor_lib.engine.solver.sqp.globalization import Filter

    filt = Filter.start(theta0=1.0)
    filt.taken(theta=1.0, f=10.0, slope=-1.0, alpha=1.0)  # an h-type step: (1, 10) enters, with its margins
    assert filt.pairs == [(1.0 - 1e-5, 10.0 - 1e-5)]
    # from (0.5, 12): a trial worse in both than a filter pair is refused, better in one is judged
    assert not filt.acceptable(0.5, 12.0, -1.0, 1.0, theta_t=1.2, f_t=11.0)
    assert filt.acceptable(0.5, 12.0, -1.0, 1.0, theta_t=0.4, f_t=12.5)
    assert not filt.acceptable(0.5, 12.0, -1.0, 1.0, theta_t=0.6, f_t=12.5)  # no progress on either
    assert not filt.acceptable(0.5, 12.0, -1.0, 1.0, theta_t=np.nan, f_t=1.0)
    assert not filt.acceptable(0.5, 12.0, -1.0, 1.0, theta_t=0.1, f_t=np.inf)
    # at a feasible point with a descent direction the step is f-type: Armijo on the objective
    assert filt.f_type(0.0, -1.0, 1.0)
    assert filt.acceptable(0.0, 12.0, -1.0, 1.0, theta_t=0.0, f_t=11.0)
    assert not filt.acceptable(0.0, 12.0, -1.0, 1.0, theta_t=0.0, f_t=12.0)


def test_the_filter_refuses_a_violation_above_its_envelope():
    from quadrotor_lib.engine.solver.sqp.globalization import THETA_MAX, Filter

    filt = Filter.start(theta0=0.0)  # a feasible start: the envelope is THETA_MAX
    assert filt.theta_max == THETA_MAX
    assert filt.acceptable(0.0, 12.0, -1.0, 1.0, theta_t=0.9 * THETA_MAX, f_t=1.0)
    assert not filt.acceptable(0.0, 12.0, -1.0, 1.0, theta_t=1.1 * THETA_MAX, f_t=1.0)


def test_an_acrobot_guess_whose_first_full_step_leaves_feasibility_far_behind_converges():
    # random torques spin the acrobot (rates near 20 rad/s); with IPOPT's envelope (1e4) the first full step
    # is taken and the solve ends with a failed line search at iteration 91
    from quadrotor_lib.engine.examples import acrobot

    problem = acrobot()
    lo, hi = problem.control_bounds()
    rng = np.random.default_rng(5)
    guesses = [lo + (hi - lo) * rng.random((problem.horizon, problem.nu)) for _ in range(3)]
    result = solve_sqp(problem, problem.rollout(guesses[2]), guesses[2], SQPOptions(max_iterations=200))
    assert result.converged, result.message


def _policy(opts: SQPOptions):
    """A Hessian policy of the pendulum with ``opts`` (for its memory alone)."""
    from quadrotor_lib.engine.solver.sqp.hessian_policy import HessianPolicy

    problem = pendulum()
    return HessianPolicy(problem, OCPQP(problem), opts, "exact", make_qp_solver("default"))


def test_damping_is_capped_and_left_alone_by_gauss_newton_steps():
    opts = SQPOptions()
    memory = _policy(opts)
    memory.stepped(0.1, lagrangian=False)  # a short Gauss-Newton step: no damping
    assert memory.damping == 0.0
    for _ in range(40):  # short Lagrangian steps: the damping grows, to a cap
        memory.stepped(0.1, lagrangian=True)
    assert memory.damping == pytest.approx(1e4 * opts.damping_init)
    memory.stepped(1.0, lagrangian=True)  # a full step divides it by 3
    assert memory.damping == pytest.approx(1e4 * opts.damping_init / 3)
    off = _policy(SQPOptions(damping_init=0.0))
    off.stepped(0.1, lagrangian=True)
    assert off.damping == 0.0


def test_a_failed_lagrangian_hessian_is_skipped_for_doubling_runs_up_to_max_skip():
    from quadrotor_lib.engine.solver.sqp.hessian_policy import MAX_SKIP

    memory, runs = _policy(SQPOptions()), []
    for _ in range(8):
        memory.gave_up()
        runs.append(memory.skip)
        while memory.lagrangian_skipped:
            memory.skip -= 1
    assert runs[:4] == [1, 2, 4, 8]
    assert max(runs) == MAX_SKIP and runs[-1] == MAX_SKIP


@pytest.mark.parametrize("backend", ["osqp", "piqp", "proxqp"])
def test_infeasible_qp_other_backends(backend):
    if backend not in qpsolvers.available_solvers:
        pytest.skip(f"qpsolvers backend {backend!r} not installed")
    x_min = np.full((DI_N + 1, 2), -np.inf)
    x_min[1, 0] = 1.0
    result = solve_sqp(double_integrator(x_min=x_min), options=SQPOptions(qp_solver=backend, hessian="gauss-newton"))
    assert not result.converged
    assert result.status in ("qp_infeasible", "qp_failed")
    assert backend in result.message


# --------------------------------------------------------------------------- result fields


def test_result_fields(pendulum_solution):
    problem, result = pendulum_solution
    N, nx, nu = problem.horizon, problem.nx, problem.nu
    assert isinstance(result, SQPResult)
    assert result.states.shape == (N + 1, nx)
    assert result.controls.shape == (N, nu)
    assert result.costates.shape == (N + 1, nx)
    assert result.state_bound_multipliers.shape == (N + 1, nx)
    assert result.control_bound_multipliers.shape == (N, nu)
    assert np.all(result.state_bound_multipliers == 0)  # the pendulum has no state bounds
    assert result.qp_solver == "active-set, then interior-point, then clarabel"
    assert result.message
    assert result.stationarity <= SQPOptions().tol_stationarity
    assert len(result.history) == result.iterations
    for k, entry in enumerate(result.history):
        assert isinstance(entry, SQPIteration)
        assert entry.iteration == k
        for name in ("cost", "merit", "primal_infeasibility", "stationarity", "step_length", "qp_time"):
            assert np.isfinite(getattr(entry, name)), name
        assert 0 < entry.step_length <= 1
        assert entry.qp_time >= 0 and entry.assembly_time >= 0 and entry.line_search_time >= 0
        assert entry.qp_solves >= 1 or (entry.active_set and entry.kkt_solves >= 1)
    # history is measured at the iterate each QP was built on: the last one is not yet
    # converged, the returned point is; the first one is the default guess (rollout of u_ref = 0)
    last = result.history[-1]
    assert max(last.stationarity, last.complementarity) > SQPOptions().tol_stationarity or (
        last.primal_infeasibility > SQPOptions().tol_primal
    )
    np.testing.assert_allclose(
        result.history_array("cost")[0], problem.objective(problem.rollout(np.zeros((N, nu))), np.zeros((N, nu)))
    )
    breakdown = result.time_breakdown()
    assert set(breakdown) == {"qp", "assembly", "line_search", "other"}
    assert all(np.isfinite(v) and v >= 0 for v in breakdown.values())
    assert breakdown["qp"] == pytest.approx(result.history_array("qp_time").sum())
    assert result.solve_time >= 0
    assert "converged" in repr(result)


def test_solver_is_silent_by_default(capsys):
    solve_sqp(pendulum())
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_verbose_prints_one_line_per_iteration(capsys):
    result = solve_sqp(double_integrator(), options=SQPOptions(verbose=True))
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("it ")]
    assert len(lines) == result.iterations >= 1


def test_problem_is_not_modified(pendulum_solution):
    problem = pendulum()
    x_ref = problem.x_ref.copy()
    x_guess = np.zeros((PD_N + 1, 2))
    u_guess = np.zeros((PD_N, 1))
    solve_sqp(problem, x_guess, u_guess, options=SQPOptions(max_iterations=3))
    np.testing.assert_array_equal(problem.x_ref, x_ref)
    np.testing.assert_array_equal(x_guess, 0.0)
    np.testing.assert_array_equal(u_guess, 0.0)


def test_gauss_newton_step_with_zero_curvature_is_accepted():
    # a zero cost makes the Gauss-Newton Hessian zero along every step: the curvature test
    # guards the exact Hessian only, so this convex (feasibility) problem must still solve
    zero = np.zeros((2, 2))
    problem = double_integrator(Q=zero, R=np.zeros((1, 1)), Q_terminal=zero)
    result = solve_sqp(problem, x_guess=np.zeros((DI_N + 1, 2)), options=SQPOptions(hessian="gauss-newton"))
    assert result.status != "qp_failed", result.message
    assert result.primal_infeasibility <= 1e-8


@pytest.mark.parametrize("field", ["armijo", "penalty_margin", "curvature_threshold", "inertia_delta_init"])
def test_sqp_options_reject_bad_values(field):
    with pytest.raises(ValueError, match=field):
        SQPOptions(**{field: -1.0})


def test_wrong_callback_shapes_are_named():
    bad = double_integrator(dynamics_jacobians=lambda X, U: (np.zeros((len(X), 2, 2)), np.zeros((len(X), 1, 2))))
    with pytest.raises(ValueError, match="dynamics_jacobians"):
        solve_sqp(bad)
    bad = double_integrator(dynamics=lambda X, U: X[:, :1])
    with pytest.raises(ValueError, match="problem.dynamics must"):
        solve_sqp(bad)


def test_qp_matrices_do_not_share_the_structure_arrays():
    """A backend may compact a matrix in place (qpsolvers' SIP wrapper calls ``eliminate_zeros``): the
    Hessian and Jacobian ``OCPQP`` returns must not share index arrays with the structure it keeps."""
    import scipy.sparse as sp


    problem = double_integrator()
    qp = OCPQP(problem)
    N, nx, nu = problem.horizon, problem.nx, problem.nu
    A, B = np.zeros((N, nx, nx)), np.zeros((N, nx, nu))  # explicit zeros in the Jacobian
    C = qp.constraint_jacobian(A, B)
    H = qp.hessian_matrix(problem, np.zeros((N, nx + nu, nx + nu)))
    before = [qp.constraint_jacobian(np.ones((N, nx, nx)), np.ones((N, nx, nu))).nnz, qp.hessian_matrix(
        problem, np.ones((N, nx + nu, nx + nu))).nnz]
    for M in (C, H):
        sp.csc_matrix(M, dtype=np.float64).eliminate_zeros()  # what the SIP wrapper does to its inputs
    after = [qp.constraint_jacobian(np.ones((N, nx, nx)), np.ones((N, nx, nu))).nnz, qp.hessian_matrix(
        problem, np.ones((N, nx + nu, nx + nu))).nnz]
    assert after == before
