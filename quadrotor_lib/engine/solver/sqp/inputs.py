"""Checks of what the caller passes to :func:`~quadrotor_lib.engine.solver.solve_sqp`: guesses and callbacks."""

from __future__ import annotations

import numpy as np

from ...ocp import OptimalControlProblem
from ..errors import InvalidInputError

__all__ = ["initial_guess", "check_callbacks"]


def initial_guess(problem: OptimalControlProblem, x_guess, u_guess, costate_guess):
    """Checked (X, U, lam) to start from (see :func:`solve_sqp`)."""
    N, nx, nu = problem.horizon, problem.nx, problem.nu
    ul, uh = problem.control_bounds()
    if u_guess is None:
        U = np.clip(problem.u_ref, ul, uh)
    else:
        U = np.asarray(u_guess, dtype=float)
        if U.shape != (N, nu):
            raise InvalidInputError(f"u_guess must have shape ({N}, {nu}), got {U.shape}")
    if x_guess is None:
        with np.errstate(all="ignore"):
            X = problem.rollout(U)
        if not np.all(np.isfinite(X)):
            X = problem.x_ref.copy()
    else:
        X = np.asarray(x_guess, dtype=float)
        if X.shape != (N + 1, nx):
            raise InvalidInputError(f"x_guess must have shape ({N + 1}, {nx}), got {X.shape}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
        raise InvalidInputError("x_guess and u_guess must be finite (no NaN or inf)")
    lam = np.zeros((N + 1, nx)) if costate_guess is None else np.array(costate_guess, dtype=float)
    if lam.shape != (N + 1, nx):
        raise InvalidInputError(f"costate_guess must have shape ({N + 1}, {nx}), got {lam.shape}")
    return X, U, lam


def check_callbacks(problem: OptimalControlProblem, X: np.ndarray, U: np.ndarray, exact: bool) -> None:
    """Call the user's dynamics callbacks once and check the shapes they return."""
    N, nx, nu = problem.horizon, problem.nx, problem.nu
    expected = {
        "dynamics": (problem.dynamics(X[:-1], U), [(N, nx)]),
        "dynamics_jacobians": (problem.dynamics_jacobians(X[:-1], U), [(N, nx, nx), (N, nx, nu)]),
    }
    if exact:
        H = problem.dynamics_hessian(X[:-1], U, np.zeros((N, nx)))
        expected["dynamics_hessian"] = ((H,), [(N, nx + nu, nx + nu)])
    for name, (out, shapes) in expected.items():
        outs = (out,) if isinstance(out, np.ndarray) else tuple(out)
        got = [np.shape(o) for o in outs]
        if got != shapes:
            raise InvalidInputError(f"problem.{name} must return arrays of shapes {shapes} for N={N} stages, got {got}")
