r"""The RTI control law as a time-varying affine state feedback, and the active sets of a plan.

One real-time iteration solves a single QP, linearized at the shifted previous prediction
:math:`(\bar x_k, \bar u_k)`. Where no thrust bound is active, that QP is an equality-constrained
linear-quadratic problem, so its first control depends affinely on the measured state:

.. math::

    u_0(\hat x) = \bar u_0 + k_0 + K_0\,(\hat x - \bar x_0) + O(\|\hat x - \bar x_0\|^2),

with :math:`K_0` from the backward Riccati recursion of the Gauss--Newton QP
(:math:`A_k = \partial F/\partial x`, :math:`B_k = \partial F/\partial u` at the linearization
point, MPC weights :math:`Q, R, Q_N`):

.. math::

    P_N = Q_N,\qquad
    K_k = -(R + B_k^\top P_{k+1} B_k)^{-1} B_k^\top P_{k+1} A_k,\qquad
    P_k = Q + A_k^\top P_{k+1} (A_k + B_k K_k).

Inactive bounds (thrusts strictly inside :math:`[u_{\min}, u_{\max}]`, soft altitude rows
with zero slack) do not change the solution locally and are ignored; where a thrust bound
is active the law saturates and :math:`K_0` no longer applies to that thrust.
"""

from __future__ import annotations

import numpy as np

from .model import NU, NX, THETA, QuadrotorParams, check_params, dynamics_jacobians

__all__ = ["riccati_gains", "rti_linearization", "active_bounds"]


def riccati_gains(
    states: np.ndarray, controls: np.ndarray, Q: np.ndarray, R: np.ndarray, Q_N: np.ndarray,
    params: QuadrotorParams | None = None,
) -> np.ndarray:
    r"""Feedback gains :math:`K_k`, :math:`k = 0..N-1`, of the LQ problem linearized along a trajectory.

    Parameters
    ----------
    states : ndarray, shape (N+1, 6)
        Linearization states :math:`\bar x_k` (only :math:`\bar x_0..\bar x_{N-1}` enter).
    controls : ndarray, shape (N, 2)
        Linearization controls :math:`\bar u_k`.
    Q, R, Q_N : ndarray
        Stage state (6, 6), stage control (2, 2) and terminal (6, 6) weights.
    params : QuadrotorParams, optional

    Returns
    -------
    ndarray, shape (N, 2, 6)
        :math:`K_k` such that :math:`\delta u_k = K_k\,\delta x_k` minimizes the LQ cost-to-go.

    Raises
    ------
    ValueError
        If the shapes do not match (N+1, 6), (N, 2), (6, 6), (2, 2), (6, 6).
    """
    p = check_params(params)
    X = np.asarray(states, dtype=float)
    U = np.asarray(controls, dtype=float)
    if U.ndim != 2 or U.shape[1] != NU or X.shape != (len(U) + 1, NX):
        raise ValueError(f"states must be (N+1, {NX}) and controls (N, {NU}), got {X.shape} and {U.shape}")
    Q, R, Q_N = (np.asarray(a, dtype=float) for a in (Q, R, Q_N))
    for name, a, n in (("Q", Q, NX), ("R", R, NU), ("Q_N", Q_N, NX)):
        if a.shape != (n, n):
            raise ValueError(f"{name} must have shape ({n}, {n}), got {a.shape}")
    A, B = dynamics_jacobians(X[:-1], U, p)
    N = len(U)
    K = np.empty((N, NU, NX))
    P = Q_N
    for k in range(N - 1, -1, -1):
        BtP = B[k].T @ P
        K[k] = -np.linalg.solve(R + BtP @ B[k], BtP @ A[k])
        P = Q + A[k].T @ P @ (A[k] + B[k] @ K[k])
        P = 0.5 * (P + P.T)
    return K


def rti_linearization(controller, z: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
    r"""The point at which an RTI :class:`~quadrotor_lib.course.mpc.MPCController` linearizes its next QP.

    After the call at step ``i - 1``, the call at step ``i`` shifts the previous prediction
    (``controller.last_result``) by one step, appends the reference at the end and puts the
    measured state ``z`` first, its angle lifted to the reference branch as the controller lifts it:
    this returns that warm start :math:`(\bar x, \bar u)`.

    Parameters
    ----------
    controller : MPCController
        A controller that was last called at step ``i - 1``.
    z : ndarray, shape (6,)
        Measured state at step ``i`` (raw, wrapped or on the reference branch: it is lifted here).
    i : int
        Time index of the next call.

    Returns
    -------
    states (N+1, 6), controls (N, 2)

    Raises
    ------
    ValueError
        If the controller has no previous result.
    """
    last = controller.last_result
    if last is None:
        raise ValueError("the controller has not been called yet: no prediction to linearize along")
    x_ref, u_ref = controller.reference_window(i)
    X = np.vstack([last.states[1:], x_ref[-1:]])
    U = np.vstack([last.controls[1:], u_ref[-1:]])
    X[0] = np.asarray(z, dtype=float)
    if controller.lift:
        X[0, THETA] = controller.lift_angle(X[0, THETA], x_ref[0, THETA])
    return X, U


def active_bounds(controls: np.ndarray, multipliers: np.ndarray, params: QuadrotorParams | None = None,
                  tol: float = 1e-6) -> np.ndarray:
    r"""Which thrust bounds are active: ``+1`` at :math:`u_{\max}`, ``-1`` at :math:`u_{\min}`, ``0`` else.

    A bound counts as active when its multiplier is nonzero (:math:`|z| > ` ``tol``) and the
    thrust is at that bound (within ``1e3 * tol``).

    Parameters
    ----------
    controls, multipliers : ndarray, shape (N, 2)
        Thrusts and the multipliers of their bounds (``SQPResult.control_bound_multipliers``).
    params : QuadrotorParams, optional
    tol : float

    Returns
    -------
    ndarray of int, shape (N, 2)
    """
    p = check_params(params)
    U = np.asarray(controls, dtype=float)
    Z = np.asarray(multipliers, dtype=float)
    if U.shape != Z.shape:
        raise ValueError(f"controls and multipliers must have the same shape, got {U.shape} and {Z.shape}")
    live = np.abs(Z) > tol
    upper = live & (U >= p.u_max - 1e3 * tol)
    lower = live & (U <= p.u_min + 1e3 * tol)
    return upper.astype(int) - lower.astype(int)
