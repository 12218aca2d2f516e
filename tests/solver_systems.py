"""Test systems of the solver tests: the double integrator (here) and, re-exported, the
example systems of :mod:`quadrotor_lib.engine.examples` (shared with ``bench_sqp.py``)."""

from __future__ import annotations

import numpy as np

from quadrotor_lib.engine import examples as benchmark_systems
from quadrotor_lib.engine.examples import (
    PD_N,
    PD_UMAX,
    cartpole,
    cartpole_dynamics,
    cartpole_hessian,
    cartpole_jacobians,
    pendulum,
    pendulum_dynamics,
    pendulum_hessian,
    pendulum_jacobians,
)
from quadrotor_lib.engine.ocp import OptimalControlProblem

# Clarabel with tight tolerances: the reference QP solution of the solver tests
TIGHT = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12, "tol_ktratio": 1e-10}

__all__ = [
    "TIGHT",
    "backend_alone_and_default",
    "benchmark_systems",
    "DI_A", "DI_B", "DI_Q", "DI_R", "DI_DT", "DI_N", "DI_QN", "DI_UMAX", "PD_N", "PD_UMAX",
    "di_dynamics", "di_jacobians", "di_x_ref", "di_zero_hessian", "double_integrator",
    "double_integrator_with_speed_limit",
    "pendulum", "pendulum_dynamics", "pendulum_jacobians", "pendulum_hessian",
    "cartpole", "cartpole_dynamics", "cartpole_jacobians", "cartpole_hessian", "finite_difference_jacobians",
]


def backend_alone_and_default(problem: OptimalControlProblem, max_iterations: int):
    """The SQP solves of ``problem`` from its zero-control rollout by the QP backend alone
    (``qp_solver="clarabel"``) and by the default solver, in that order."""
    from quadrotor_lib.engine.solver import SQPOptions, solve_sqp

    U0 = np.zeros((problem.horizon, problem.nu))
    X0 = problem.rollout(U0)
    return tuple(solve_sqp(problem, X0, U0, SQPOptions(max_iterations=max_iterations, **extra))
                 for extra in ({"qp_solver": "clarabel"}, {}))


# --------------------------------------------------------------------------- double integrator

DI_DT, DI_N, DI_UMAX = 0.1, 30, 1.0
DI_A = np.array([[1.0, DI_DT], [0.0, 1.0]])
DI_B = np.array([[0.5 * DI_DT**2], [DI_DT]])
DI_Q = np.diag([1.0, 0.1])
DI_R = np.array([[0.05]])
DI_QN = np.diag([100.0, 100.0])
DI_TARGET = 2.0


def di_dynamics(X, U):
    return X @ DI_A.T + U @ DI_B.T


def di_jacobians(X, U):
    n = len(X)
    return np.broadcast_to(DI_A, (n, 2, 2)).copy(), np.broadcast_to(DI_B, (n, 2, 1)).copy()


def di_zero_hessian(X, U, L):
    return np.zeros((len(X), 3, 3))


def di_x_ref(N=DI_N):
    x_ref = np.zeros((N + 1, 2))
    x_ref[:, 0] = DI_TARGET
    return x_ref


def double_integrator(**overrides) -> OptimalControlProblem:
    data = dict(
        horizon=DI_N,
        x0=np.zeros(2),
        dynamics=di_dynamics,
        dynamics_jacobians=di_jacobians,
        dynamics_hessian=di_zero_hessian,
        Q=DI_Q,
        R=DI_R,
        Q_terminal=DI_QN,
        x_ref=di_x_ref(),
        u_ref=np.zeros(1),
        u_min=[-DI_UMAX],
        u_max=[DI_UMAX],
        name="double integrator",
    )
    data.update(overrides)
    return OptimalControlProblem(**data)


def double_integrator_with_speed_limit(**overrides) -> OptimalControlProblem:
    """The double integrator with a speed limit of 0.4, active in the middle of the manoeuvre."""
    x_max = np.full((DI_N + 1, 2), np.inf)
    x_max[:, 1] = 0.4
    return double_integrator(x_max=x_max, **overrides)


def finite_difference_jacobians(dynamics, nx: int, nu: int, h: float = 1e-6):
    """Central-difference ``dynamics_jacobians`` from ``dynamics`` alone (what a user without
    derivatives would write): errors of about 1e-10, i.e. slightly noisy derivatives."""

    def jacobians(X, U):
        n = len(X)
        A, B = np.empty((n, nx, nx)), np.empty((n, nx, nu))
        for j in range(nx):
            e = np.zeros(nx)
            e[j] = h
            A[:, :, j] = (dynamics(X + e, U) - dynamics(X - e, U)) / (2 * h)
        for j in range(nu):
            e = np.zeros(nu)
            e[j] = h
            B[:, :, j] = (dynamics(X, U + e) - dynamics(X, U - e)) / (2 * h)
        return A, B

    return jacobians
