r"""Real-time MPC that tracks the Part-1 looping plan.

At control step :math:`i`, with measured state :math:`\hat x`, the controller solves

.. math::

    \min_{x, u}\; \sum_{k=0}^{N-1} \|x_k - x^\star_{i+k}\|_{Q}^2 + \|u_k - u^\star_{i+k}\|_{R}^2
        + \|x_N - x^\star_{i+N}\|_{Q_N}^2 + \rho \sum_k \max(0, y_{\min} - p_{y,k})

    \text{s.t.}\; x_0 = \hat x,\; x_{k+1} = F(x_k, u_k),\; 0 \le u_k \le 10,

and applies :math:`u_0` (the receding-horizon control law). The reference
:math:`(x^\star, u^\star)` is the Part-1 *optimal trajectory* (not the geometric
reference it was designed from): it is dynamically feasible, so in the absence of
pushes the MPC reproduces it with zero cost, and it carries the full timing of the
manoeuvre. Past its end the reference holds the final hover.

- **Warm start**: the previous primal solution and costates are shifted by one step
  (the last knot repeats the reference).
- **Real-time iteration** (``mode="rti"``): one SQP iteration (one QP, full step) per
  control step, the standard RTI scheme; ``mode="sqp"`` iterates to convergence (with
  the merit line search, at most 20 iterations by default). A call whose time index does
  not move forward (e.g. the first step of a new run) cold-starts from the reference.
- **Soft altitude constraint**: with ``min_altitude``, :math:`p_y \ge y_{\min}` is an L1
  exact penalty with weight :math:`\rho` (larger than the multipliers of the hard
  problem at every knot the controls can influence, so it is exact whenever the hard
  problem is feasible); after a push the
  predicted states may be unable to satisfy it, and a hard constraint would make the
  QP infeasible exactly when control matters most.
- **Fallback**: if the QP fails, the controller applies the next control of the shifted
  previous plan (or hover when none) and counts the failure. The returned control is
  always finite and inside the thrust bounds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .looping import looping_initial_guess, looping_problem, quadrotor_ocp
from .model import NU, NX, QuadrotorParams, check_params, hover_thrust
from .ocp import check_positive_int
from .solver import OCPQP, SQPOptions, SQPResult, solve_sqp

__all__ = ["MPCController", "MPCStats", "MPCWeights"]

_OK_STATUSES = ("converged", "max_iterations", "line_search_failed")


@dataclass(frozen=True)
class MPCWeights:
    """Diagonal weights of the MPC tracking cost (state order ``[px, vx, py, vy, theta, omega]``)."""

    q: tuple[float, ...] = (200.0, 10.0, 200.0, 10.0, 20.0, 1.0)
    r: tuple[float, float] = (0.1, 0.1)
    terminal_scale: float = 10.0

    @property
    def Q(self) -> np.ndarray:
        return np.diag(np.asarray(self.q, dtype=float))

    @property
    def R(self) -> np.ndarray:
        return np.diag(np.asarray(self.r, dtype=float))

    @property
    def Q_terminal(self) -> np.ndarray:
        return self.terminal_scale * self.Q


@dataclass
class MPCStats:
    """Per-step statistics of an :class:`MPCController` (one entry per call)."""

    solve_time: list[float] = field(default_factory=list)
    sqp_iterations: list[int] = field(default_factory=list)
    qp_status: list[str] = field(default_factory=list)
    failed: list[bool] = field(default_factory=list)
    cost: list[float] = field(default_factory=list)
    max_slack: list[float] = field(default_factory=list)

    @property
    def failures(self) -> int:
        """Number of steps where the QP failed and the fallback was applied."""
        return int(sum(self.failed))

    def summary(self) -> dict[str, float]:
        """Median, 99th percentile and maximum solve time (s), mean iterations, failures."""
        t = np.asarray(self.solve_time) if self.solve_time else np.zeros(1)
        return {
            "steps": len(self.solve_time),
            "median_solve_time": float(np.median(t)),
            "p99_solve_time": float(np.percentile(t, 99)),
            "max_solve_time": float(t.max()),
            "mean_sqp_iterations": float(np.mean(self.sqp_iterations)) if self.sqp_iterations else 0.0,
            "failures": self.failures,
        }


class MPCController:
    """Receding-horizon controller callable as ``controller(z, i) -> u`` by :func:`simulate`.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Model parameters (course values by default).
    horizon : int
        Prediction horizon :math:`N` (steps).
    mode : {"rti", "sqp"}
        One SQP iteration per step, or SQP to convergence.
    min_altitude : float, optional
        Soft lower bound on :math:`p_y` of every predicted state.
    plan : SQPResult or tuple of arrays, optional
        The trajectory to track, ``(states (T+1, 6), controls (T, 2))``. Default: the
        Part-1 optimal looping, solved with the same ``min_altitude`` as a hard bound.
    weights : MPCWeights, optional
    slack_penalty : float
        L1 weight :math:`\\rho` of the soft altitude constraint.
    qp_solver : str, optional
        qpsolvers backend for the QPs (overrides ``sqp_options.qp_solver``; default Clarabel).
    sqp_options : SQPOptions, optional
        SQP settings. Default: Gauss-Newton Hessian (the standard choice for tracking a
        feasible plan: the residuals are small, so it is nearly exact, and every QP is
        convex with no re-solve, which keeps the worst-case step time low), at most 20
        iterations in ``"sqp"`` mode; ``"rti"`` mode forces one iteration and full steps.
    """

    def __init__(
        self,
        params: QuadrotorParams | None = None,
        horizon: int = 50,
        mode: str = "rti",
        min_altitude: float | None = None,
        plan: SQPResult | tuple[np.ndarray, np.ndarray] | None = None,
        weights: MPCWeights | None = None,
        slack_penalty: float = 1e4,
        qp_solver: str | None = None,
        sqp_options: SQPOptions | None = None,
    ) -> None:
        p = check_params(params)
        horizon = check_positive_int(horizon, "horizon")
        if mode not in ("rti", "sqp"):
            raise ValueError(f"mode must be 'rti' or 'sqp', got {mode!r}")
        if min_altitude is not None and not isinstance(min_altitude, int | float | np.number):
            raise TypeError(f"min_altitude must be a number or None, got {type(min_altitude).__name__}")
        if not isinstance(slack_penalty, int | float | np.number) or not (
            np.isfinite(slack_penalty) and slack_penalty > 0
        ):
            raise ValueError(f"slack_penalty must be a finite positive number, got {slack_penalty!r}")
        self.params, self.horizon, self.mode, self.min_altitude = p, horizon, mode, min_altitude
        if weights is not None and not isinstance(weights, MPCWeights):
            raise TypeError(f"weights must be an MPCWeights, got {type(weights).__name__}")
        if sqp_options is not None and not isinstance(sqp_options, SQPOptions):
            raise TypeError(f"sqp_options must be an SQPOptions, got {type(sqp_options).__name__}")
        self.weights = weights or MPCWeights()
        if plan is None:
            plan_problem = looping_problem(p, min_altitude=min_altitude)
            plan = solve_sqp(plan_problem, *looping_initial_guess(plan_problem, p))
        if isinstance(plan, SQPResult):
            plan_x, plan_u = plan.states, plan.controls
        else:
            if not isinstance(plan, tuple | list) or len(plan) != 2:
                raise ValueError("plan must be an SQPResult or a pair (states, controls)")
            plan_x, plan_u = (np.asarray(a, dtype=float) for a in plan)
        if plan_x.ndim != 2 or plan_x.shape[1] != NX or plan_u.shape != (len(plan_x) - 1, NU):
            raise ValueError(
                f"plan must be (states (T+1, {NX}), controls (T, {NU})), got {plan_x.shape}, {plan_u.shape}"
            )
        if not (np.all(np.isfinite(plan_x)) and np.all(np.isfinite(plan_u))):
            raise ValueError("plan states and controls must be finite (no NaN or inf)")
        hover_x = plan_x[-1].copy()
        hover_x[[1, 3, 5]] = 0.0
        hover_u = np.full(NU, hover_thrust(p))
        pad = self.horizon + 1
        self.reference_states = np.vstack([plan_x, np.repeat(hover_x[None], pad, axis=0)])
        self.reference_controls = np.vstack([plan_u, np.repeat(hover_u[None], pad, axis=0)])
        self.plan_length = len(plan_u)
        N = self.horizon
        w = self.weights
        self.problem = quadrotor_ocp(
            p, N, plan_x[0].copy(), w.Q, w.R, w.Q_terminal, self.reference_states[: N + 1].copy(),
            self.reference_controls[:N].copy(), min_altitude=min_altitude,
            state_bound_penalty=slack_penalty if min_altitude is not None else None, name="mpc",
        )
        self.qp = OCPQP(self.problem)
        base = sqp_options or SQPOptions(hessian="gauss-newton", max_iterations=20)
        if qp_solver is not None:
            base = replace(base, qp_solver=qp_solver)
        if mode == "rti":
            self.sqp_options = replace(base, max_iterations=1, line_search=False)
        else:
            self.sqp_options = base
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the warm start and the statistics."""
        self._X: np.ndarray | None = None
        self._U: np.ndarray | None = None
        self._lam: np.ndarray | None = None
        self._last_i: int | None = None
        self.stats = MPCStats()
        self.last_result: SQPResult | None = None

    def reference_window(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Reference states (N+1, 6) and controls (N, 2) seen at step ``i``."""
        last_x, last_u = len(self.reference_states) - 1, len(self.reference_controls) - 1
        xs = self.reference_states[np.minimum(np.arange(i, i + self.horizon + 1), last_x)]
        us = self.reference_controls[np.minimum(np.arange(i, i + self.horizon), last_u)]
        return xs, us

    def _warm_start(self, z: np.ndarray, i: int, x_ref: np.ndarray, u_ref: np.ndarray):
        # cold start on the first call, and when time does not move forward (a new run)
        if self._X is None or self._last_i is None or i <= self._last_i:
            return x_ref.copy(), u_ref.copy(), None
        shift = i - self._last_i
        shift = min(shift, self.horizon)
        X = np.vstack([self._X[shift:], x_ref[-shift:]])
        U = np.vstack([self._U[shift:], u_ref[-shift:]])
        lam = np.vstack([self._lam[shift:], np.repeat(self._lam[-1:], shift, axis=0)])
        X[0] = z
        return X, U, lam

    # ------------------------------------------------------------------ control law
    def __call__(self, z: np.ndarray, i: int) -> np.ndarray:
        """Control for measured state ``z`` at time index ``i`` (always finite, within bounds)."""
        z = np.asarray(z, dtype=float)
        if z.shape != (NX,):
            raise ValueError(f"z must have shape ({NX},), got {z.shape}")
        if not np.all(np.isfinite(z)):
            raise ValueError(f"z must be finite, got {z}")
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or i < 0:
            raise ValueError(f"i must be a non-negative integer time index, got {i!r}")
        t0 = time.perf_counter()
        p, prob = self.params, self.problem
        x_ref, u_ref = self.reference_window(int(i))
        prob.x0[:] = z
        prob.x_ref[:] = x_ref
        prob.u_ref[:] = u_ref
        X, U, lam = self._warm_start(z, int(i), x_ref, u_ref)
        result = solve_sqp(prob, X, U, self.sqp_options, costate_guess=lam, qp=self.qp)
        ok = result.status in _OK_STATUSES and np.all(np.isfinite(result.controls)) and np.all(
            np.isfinite(result.states)
        )
        if ok:
            self._X, self._U, self._lam = result.states, result.controls, result.costates
            u = result.controls[0]
        else:
            # fallback: the shifted previous plan (already in U), or hover
            u = U[0] if self._U is not None else np.full(NU, hover_thrust(p))
            self._X, self._U = X, U
            self._lam = lam if lam is not None else np.zeros((self.horizon + 1, NX))
        self._last_i = int(i)
        u = np.clip(np.nan_to_num(u, nan=hover_thrust(p)), p.u_min, p.u_max)
        self.last_result = result
        st = self.stats
        st.solve_time.append(time.perf_counter() - t0)
        st.sqp_iterations.append(result.iterations)
        st.qp_status.append(result.history[-1].qp_status if result.history else result.status)
        st.failed.append(not ok)
        st.cost.append(result.cost)
        if prob.state_bound_penalty is not None and ok:
            st.max_slack.append(float(prob.state_bound_violation(result.states).max()))
        else:
            st.max_slack.append(0.0)
        return u

