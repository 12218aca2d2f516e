"""Failure policy of the SQP solver: what raises, what becomes a status, what is recorded.

- bad options raise :class:`InvalidOptionError` (a ``ValueError``) at construction;
- a backend that fails a solve (raises a qpsolvers solver error, or reports no solution)
  gives a failure status, never an exception;
- anything else raised below the solver -- a programming error in the backend glue or in
  a user callback -- propagates unchanged;
- warnings of the backend are recorded in the history, not silenced.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import qpsolvers
from solver_systems import DI_N, double_integrator, pendulum

from quadrotor_lib import SQPStatus
from quadrotor_lib.engine.solver import (
    InvalidInputError,
    InvalidOptionError,
    SQPError,
    SQPOptions,
    make_qp_solver,
    solve_sqp,
)


@pytest.mark.parametrize(
    ("backend", "options", "key"),
    [
        ("clarabel", {"tol_feaz": 1e-9}, "tol_feaz"),
        ("osqp", {"eps_abz": 1e-9}, "eps_abz"),
        ("piqp", {"eps_abz": 1e-9}, "eps_abz"),
        ("proxqp", {"eps_abz": 1e-9}, "eps_abz"),
    ],
)
def test_misspelt_qp_option_raises_at_construction(backend, options, key):
    if backend not in qpsolvers.available_solvers:
        pytest.skip(f"qpsolvers backend {backend!r} not installed")
    with pytest.raises(InvalidOptionError, match=key):
        make_qp_solver(backend, **options)


@pytest.mark.parametrize("backend", ["clarabel", "osqp", "piqp", "proxqp"])
def test_qp_option_of_wrong_type_raises(backend):
    if backend not in qpsolvers.available_solvers:
        pytest.skip(f"qpsolvers backend {backend!r} not installed")
    with pytest.raises(InvalidOptionError, match="max_iter"):
        make_qp_solver(backend, max_iter="many")


def test_valid_qp_options_are_accepted():
    make_qp_solver("clarabel", max_iter=50, tol_feas=1e-9, presolve_enable=False, verbose=False)
    make_qp_solver("default", backend_options={"max_iter": 50})
    with pytest.raises(InvalidOptionError, match="settings must be a dict"):
        make_qp_solver("default", backend_options=[("max_iter", 50)])


def test_option_errors_are_value_errors_of_the_solver():
    assert issubclass(InvalidOptionError, ValueError) and issubclass(InvalidOptionError, SQPError)
    assert issubclass(InvalidInputError, ValueError) and issubclass(InvalidInputError, SQPError)
    for bad in ({"max_time": 0.0}, {"max_time": "1"}, {"line_search": "yes"}, {"hessian": "newton"},
                {"inertia_delta_growth": 1.0}, {"acceptable_iterations": 0}, {"multiplier_scale": -1.0},
                {"qp_solver": "clarabell"}, {"qp_solver": 3}):
        with pytest.raises(InvalidOptionError, match=next(iter(bad))):
            SQPOptions(**bad)


def _off_guess():
    return np.zeros((DI_N + 1, 2)) + 0.1, None


# every QP to the backend: these tests make the backend fail (the active-set path would
# solve the double integrator's QPs without calling it)
BACKEND = SQPOptions(qp_solver="clarabel")


@pytest.mark.parametrize("error", [qpsolvers.SolverError("injected"), qpsolvers.ProblemError("injected")])
def test_backend_failure_is_a_status(monkeypatch, error):
    def failing(*args, **kwargs):
        raise error

    monkeypatch.setattr(qpsolvers, "solve_problem", failing)
    result = solve_sqp(double_integrator(), *_off_guess(), options=BACKEND)
    assert result.status is SQPStatus.QP_FAILED and not result.status.usable
    assert type(error).__name__ in result.message
    assert result.history[0].qp_status.startswith(type(error).__name__)


def test_backend_without_solution_is_a_status(monkeypatch):
    monkeypatch.setattr(qpsolvers, "solve_problem", lambda problem, **kw: qpsolvers.Solution(problem, found=False))
    result = solve_sqp(pendulum(), options=BACKEND)
    assert result.status == "qp_failed" and result.iterations == 0


def test_programming_error_below_the_solver_propagates(monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("a bug, not a failed solve")

    monkeypatch.setattr(qpsolvers, "solve_problem", broken)
    with pytest.raises(RuntimeError, match="a bug"):
        solve_sqp(double_integrator(), *_off_guess(), options=BACKEND)


def test_error_in_user_callback_propagates():
    calls = {"n": 0}
    base = double_integrator()

    def jacobians(X, U):
        calls["n"] += 1
        if calls["n"] > 2:
            raise ZeroDivisionError("user bug in the Jacobians")
        return base.dynamics_jacobians(X, U)

    problem = double_integrator(dynamics_jacobians=jacobians, Q_terminal=np.diag([1e4, 1e4]))
    with pytest.raises(ZeroDivisionError, match="user bug"):
        solve_sqp(problem, options=SQPOptions())


def test_backend_warnings_are_recorded(monkeypatch):
    real = qpsolvers.solve_problem

    def warning(problem, **kwargs):
        warnings.warn("backend says hello", RuntimeWarning, stacklevel=1)
        return real(problem, **kwargs)

    monkeypatch.setattr(qpsolvers, "solve_problem", warning)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing escapes to the caller
        result = solve_sqp(double_integrator(), options=BACKEND)
    assert result.converged
    assert "backend says hello" in result.history[0].qp_warnings
    assert result.qp_warnings.count("backend says hello") == sum(h.qp_solves for h in result.history)


def test_status_is_a_string_enum():
    assert SQPStatus.CONVERGED == "converged" and str(SQPStatus.QP_INFEASIBLE) == "qp_infeasible"
    assert "infeasible" in SQPStatus.QP_INFEASIBLE
    assert SQPStatus.ACCEPTABLE.success and SQPStatus.CONVERGED.success and not SQPStatus.TIME_LIMIT.success
    assert {s for s in SQPStatus if s.usable} == {
        SQPStatus.CONVERGED, SQPStatus.ACCEPTABLE, SQPStatus.MAX_ITERATIONS, SQPStatus.TIME_LIMIT,
        SQPStatus.LINE_SEARCH_FAILED,
    }
