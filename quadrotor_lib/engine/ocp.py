r"""A generic discrete-time optimal control problem (any system, any sizes).

.. math::

    \min_{x_{0:N},\,u_{0:N-1}}\;
        \sum_{k=0}^{N-1} \Big[(x_k - \bar x_k)^\top Q (x_k - \bar x_k)
                              + (u_k - \bar u_k)^\top R (u_k - \bar u_k)\Big]
        + (x_N - \bar x_N)^\top Q_N (x_N - \bar x_N)
        \;+\; \rho \sum_{k=0}^{N} \big\| \max(0, \underline x_k - x_k, x_k - \overline x_k) \big\|_1

    \text{s.t.}\quad x_0 = \hat x_0,\qquad x_{k+1} = F(x_k, u_k),\qquad
    \underline u_k \le u_k \le \overline u_k,\qquad
    \underline x_k \le x_k \le \overline x_k \;\text{(hard when } \rho = \text{None)}.

**Cost convention**: the quadratic terms carry *no* factor 1/2, exactly as written
above (so the gradient of a stage term is :math:`2Q(x_k - \bar x_k)`). The last term is
present only when ``state_bound_penalty`` (:math:`\rho`) is set: the state bounds are
then *soft*, with an exact L1 penalty, as used by the MPC.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .checks import check_positive_int
from .cost import TrackingCost

__all__ = ["OptimalControlProblem", "DynamicsFn", "JacobianFn", "HessianFn"]

DynamicsFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
JacobianFn = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
HessianFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]



def _as_matrix(name: str, value, n: int) -> np.ndarray:
    mat = np.asarray(value, dtype=float)
    if mat.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}), got {mat.shape}")
    if not np.all(np.isfinite(mat)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    if not np.allclose(mat, mat.T):
        raise ValueError(f"{name} must be symmetric")
    if np.linalg.eigvalsh(0.5 * (mat + mat.T)).min() < -1e-10 * max(1.0, np.abs(mat).max()):
        raise ValueError(f"{name} must be positive semidefinite")
    return mat


def _as_trajectory(name: str, value, rows: int, cols: int, allow_inf: bool = False) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape == (cols,):
        arr = np.broadcast_to(arr, (rows, cols)).copy()
    if arr.shape != (rows, cols):
        raise ValueError(f"{name} must have shape ({rows}, {cols}) or ({cols},), got {arr.shape}")
    if np.any(np.isnan(arr)) or (not allow_inf and not np.all(np.isfinite(arr))):
        raise ValueError(f"{name} must be finite" + (" or +-inf (no NaN)" if allow_inf else " (no NaN or inf)"))
    return arr


@dataclass
class OptimalControlProblem:
    """Data of a discrete-time optimal control problem (see the module docstring).

    Parameters
    ----------
    horizon : int
        Number of control intervals :math:`N \\ge 1`.
    x0 : ndarray, shape (nx,)
        Initial state :math:`\\hat x_0`.
    dynamics : callable
        ``dynamics(X, U) -> X_next`` with ``X`` (N, nx), ``U`` (N, nu), vectorized over rows.
    dynamics_jacobians : callable
        ``dynamics_jacobians(X, U) -> (A, B)`` with ``A`` (N, nx, nx), ``B`` (N, nx, nu).
    Q, R, Q_terminal : ndarray
        Symmetric positive semidefinite weights, shapes (nx, nx), (nu, nu), (nx, nx).
    x_ref : ndarray, shape (N+1, nx)
        State reference :math:`\\bar x_k`.
    u_ref : ndarray, shape (N, nu)
        Control reference :math:`\\bar u_k`.
    u_min, u_max : ndarray, shape (nu,) or (N, nu)
        Control bounds (finite or +-inf).
    x_min, x_max : ndarray, shape (N+1, nx) or None
        State bounds, +-inf where free; ``None`` for no state bound.
    dynamics_hessian : callable, optional
        ``dynamics_hessian(X, U, L) -> H`` with ``H[k] = sum_i L[k, i] * hess F_i(x_k, u_k)``
        of shape (N, nx+nu, nx+nu). Enables the exact-Hessian SQP.
    state_bound_penalty : float, optional
        When set, the state bounds are soft with this exact L1 penalty weight.
    name : str
        A label used in reports.
    """

    horizon: int
    x0: np.ndarray
    dynamics: DynamicsFn
    dynamics_jacobians: JacobianFn
    Q: np.ndarray
    R: np.ndarray
    Q_terminal: np.ndarray
    x_ref: np.ndarray
    u_ref: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray
    x_min: np.ndarray | None = None
    x_max: np.ndarray | None = None
    dynamics_hessian: HessianFn | None = None
    state_bound_penalty: float | None = None
    name: str = "ocp"

    def __post_init__(self) -> None:
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int | np.integer):
            raise TypeError(f"horizon must be an integer, got {type(self.horizon).__name__}")
        self.horizon = check_positive_int(self.horizon, "horizon")
        x0 = np.asarray(self.x0, dtype=float)
        if x0.ndim != 1 or x0.size == 0:
            raise ValueError(f"x0 must be a non-empty 1-D array of shape (nx,), got shape {x0.shape}")
        if not np.all(np.isfinite(x0)):
            raise ValueError("x0 must be finite (no NaN or inf)")
        self.x0 = x0
        nx, N = x0.size, self.horizon
        R = np.asarray(self.R, dtype=float)
        if R.ndim != 2 or R.shape[0] != R.shape[1] or R.shape[0] == 0:
            raise ValueError(f"R must be a square (nu, nu) matrix, got shape {R.shape}")
        nu = R.shape[0]
        self.Q = _as_matrix("Q", self.Q, nx)
        self.R = _as_matrix("R", R, nu)
        self.Q_terminal = _as_matrix("Q_terminal", self.Q_terminal, nx)
        self.x_ref = _as_trajectory("x_ref", self.x_ref, N + 1, nx)
        self.u_ref = _as_trajectory("u_ref", self.u_ref, N, nu)
        u_min = np.asarray(self.u_min, dtype=float)
        u_max = np.asarray(self.u_max, dtype=float)
        lo = _as_trajectory("u_min", u_min, N, nu, allow_inf=True)
        hi = _as_trajectory("u_max", u_max, N, nu, allow_inf=True)
        if np.any(lo > hi):
            k, j = np.argwhere(lo > hi)[0]
            raise ValueError(f"u_min must be <= u_max, but u_min[{k}, {j}]={lo[k, j]} > u_max[{k}, {j}]={hi[k, j]}")
        self.u_min, self.u_max = u_min, u_max
        for name in ("x_min", "x_max"):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, _as_trajectory(name, value, N + 1, nx, allow_inf=True))
        xl, xu = self.state_bounds()
        if np.any(xl > xu):
            k, j = np.argwhere(xl > xu)[0]
            raise ValueError(f"x_min must be <= x_max, but x_min[{k}, {j}]={xl[k, j]} > x_max[{k}, {j}]={xu[k, j]}")
        if self.state_bound_penalty is None and (np.any(x0 < xl[0] - 1e-12) or np.any(x0 > xu[0] + 1e-12)):
            raise ValueError("x0 violates the hard state bounds x_min[0] <= x0 <= x_max[0]: the problem is infeasible")
        if self.state_bound_penalty is not None and not (
            np.isfinite(self.state_bound_penalty) and self.state_bound_penalty > 0
        ):
            raise ValueError(f"state_bound_penalty must be a finite positive number, got {self.state_bound_penalty!r}")
        for name in ("dynamics", "dynamics_jacobians"):
            if not callable(getattr(self, name)):
                raise TypeError(f"{name} must be callable")
        if self.dynamics_hessian is not None and not callable(self.dynamics_hessian):
            raise TypeError("dynamics_hessian must be callable or None")

    # ------------------------------------------------------------------ repeated solves
    def update(
        self,
        *,
        x0: np.ndarray | None = None,
        x_ref: np.ndarray | None = None,
        u_ref: np.ndarray | None = None,
        x_min: np.ndarray | None = None,
        x_max: np.ndarray | None = None,
    ) -> OptimalControlProblem:
        """Change the data of a problem that is solved again and again (MPC), with checks.

        Only what changes between control steps can be updated: the initial state
        :math:`\\hat x_0`, the references :math:`\bar x_k, \bar u_k` and the *values* of
        existing state bounds. What stays frozen is everything a prebuilt QP structure
        (:class:`~quadrotor_lib.engine.solver.OCPQP`) depends on: the horizon and sizes, the
        dynamics, the weights, the control bounds, *which* state bounds are finite, and
        whether they are soft. A new bound array must therefore be finite exactly where the
        old one is. Returns the problem itself, so calls can be chained.

        Raises
        ------
        ValueError
            On a wrong shape, a NaN, a change of the finite pattern of a bound, or (hard
            bounds) an ``x0`` outside them; the problem is left unchanged then.
        """
        N, nx = self.horizon, self.nx
        new: dict[str, np.ndarray] = {}
        if x0 is not None:
            arr = np.asarray(x0, dtype=float)
            if arr.shape != (nx,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"x0 must be a finite array of shape ({nx},), got {arr.shape}")
            new["x0"] = arr
        if x_ref is not None:
            new["x_ref"] = _as_trajectory("x_ref", x_ref, N + 1, nx)
        if u_ref is not None:
            new["u_ref"] = _as_trajectory("u_ref", u_ref, N, self.nu)
        for name, value in (("x_min", x_min), ("x_max", x_max)):
            if value is None:
                continue
            old = getattr(self, name)
            if old is None:
                raise ValueError(f"{name} can only be updated where the problem was built with one")
            arr = _as_trajectory(name, value, N + 1, nx, allow_inf=True)
            if not np.array_equal(np.isfinite(arr), np.isfinite(old)):
                raise ValueError(f"{name} must stay finite exactly where it was (the QP structure is frozen)")
            new[name] = arr
        lo = new.get("x_min", self.x_min)
        hi = new.get("x_max", self.x_max)
        lo = np.full((N + 1, nx), -np.inf) if lo is None else lo
        hi = np.full((N + 1, nx), np.inf) if hi is None else hi
        if np.any(lo > hi):
            raise ValueError("updated state bounds need x_min <= x_max")
        start = new.get("x0", self.x0)
        if self.state_bound_penalty is None and (np.any(start < lo[0] - 1e-12) or np.any(start > hi[0] + 1e-12)):
            raise ValueError("x0 violates the hard state bounds x_min[0] <= x0 <= x_max[0]: the problem is infeasible")
        for name, arr in new.items():
            setattr(self, name, arr)
        return self

    # ------------------------------------------------------------------ sizes
    @property
    def nx(self) -> int:
        """State dimension."""
        return self.x0.size

    @property
    def nu(self) -> int:
        """Control dimension."""
        return self.R.shape[0]

    # ------------------------------------------------------------------ bounds
    def control_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Control bounds broadcast to shape (N, nu)."""
        shape = (self.horizon, self.nu)
        return np.broadcast_to(self.u_min, shape), np.broadcast_to(self.u_max, shape)

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """State bounds as two (N+1, nx) arrays, +-inf where free."""
        shape = (self.horizon + 1, self.nx)
        lo = np.full(shape, -np.inf) if self.x_min is None else self.x_min
        hi = np.full(shape, np.inf) if self.x_max is None else self.x_max
        return lo, hi

    # ------------------------------------------------------------------ evaluation
    @property
    def cost(self) -> TrackingCost:
        """The tracking cost :math:`J` (value, gradient, Hessian blocks) with the current weights and references."""
        return TrackingCost(self.Q, self.R, self.Q_terminal, self.x_ref, self.u_ref)

    def tracking_cost(self, states: np.ndarray, controls: np.ndarray) -> float:
        """Quadratic tracking cost (without the soft-bound penalty)."""
        return self.cost.value(states, controls)

    def state_bound_violation(self, states: np.ndarray) -> np.ndarray:
        """Elementwise violation :math:`\\max(0, \\underline x - x, x - \\overline x)`, shape (N+1, nx)."""
        lo, hi = self.state_bounds()
        with np.errstate(invalid="ignore"):
            return np.maximum(0.0, np.maximum(lo - states, states - hi))

    def control_bound_violation(self, controls: np.ndarray) -> np.ndarray:
        """Elementwise violation of the control bounds, shape (N, nu)."""
        lo, hi = self.control_bounds()
        return np.maximum(0.0, np.maximum(lo - controls, controls - hi))

    def objective(self, states: np.ndarray, controls: np.ndarray) -> float:
        """Full objective: tracking cost plus the L1 penalty of soft state bounds."""
        cost = self.tracking_cost(states, controls)
        if self.state_bound_penalty is not None:
            cost += self.state_bound_penalty * float(self.state_bound_violation(states).sum())
        return cost

    def dynamics_defects(self, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """Equality residuals :math:`[x_0 - \\hat x_0;\\ x_{k+1} - F(x_k, u_k)]`, shape (N+1, nx)."""
        defects = np.empty_like(states)
        defects[0] = states[0] - self.x0
        defects[1:] = states[1:] - self.dynamics(states[:-1], controls)
        return defects

    def rollout(self, controls: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        """Simulate the dynamics from ``x0`` (default: the problem's) under ``controls``."""
        X = np.empty((self.horizon + 1, self.nx))
        X[0] = self.x0 if x0 is None else x0
        for k in range(self.horizon):
            X[k + 1] = self.dynamics(X[k : k + 1], controls[k : k + 1])[0]
        return X
