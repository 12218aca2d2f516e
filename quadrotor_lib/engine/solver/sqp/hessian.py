r"""Stage blocks of the QP Hessian: exact, from finite differences of the Jacobians, or Gauss-Newton.

With the equality constraints :math:`c_{k+1} = x_{k+1} - F(x_k, u_k)` and their
multipliers :math:`\lambda_{k+1}`, the Lagrangian Hessian is block diagonal by stage,

.. math::

    H_k = \begin{bmatrix} 2Q & 0 \\ 0 & 2R \end{bmatrix}
          - \nabla^2_{(x,u)} \big(\lambda_{k+1}^\top F\big)(x_k, u_k),
    \qquad H_N = 2 Q_N,

and the Gauss-Newton Hessian keeps the first (cost) term only; :func:`with_positive_curvature` adds to it
the positive part of the second (``"positive-curvature"``, a fallback of
:mod:`~quadrotor_lib.engine.solver.sqp.hessian_policy`).

**Finite differences** (``hessian="finite-difference"``, what ``"auto"`` uses without a
``dynamics_hessian``). The second term is the Jacobian of
:math:`g_k(v) = [A_k^\top \lambda_{k+1};\ B_k^\top \lambda_{k+1}]`, :math:`v = (x_k, u_k)`,
approximated by forward differences,

.. math::

    \nabla^2 (\lambda^\top F)\, e_j \approx \frac{g_k(v_k + h_{kj} e_j) - g_k(v_k)}{h_{kj}},
    \qquad h_{kj} = 10^{-5}\,\max(1, |v_{kj}|),

then symmetrized. All :math:`N (n_x + n_u)` perturbed points go to the user's
``dynamics_jacobians`` in **one** vectorized call, so the cost is that of
:math:`n_x + n_u` Jacobian evaluations over the horizon per iteration (the unperturbed
Jacobians are the ones the QP needs anyway). The step :math:`10^{-5}` rather than
:math:`\sqrt{\epsilon}`: the truncation error (about :math:`10^{-5}` relative) does not
affect the convergence rate, while Jacobians that are themselves finite differences
(errors near :math:`10^{-10}`) would make a :math:`\sqrt{\epsilon}` step return noise.
"""

from __future__ import annotations

import numpy as np

from ...ocp import OptimalControlProblem
from ..errors import InvalidOptionError

__all__ = ["FALLBACKS", "cost_blocks", "lagrangian_blocks", "resolve_hessian", "with_positive_curvature"]

_FD_STEP = 1e-5  # relative step of the Hessian differences (see the module docstring)
FALLBACKS = ("gauss-newton", "positive-curvature")  # the convex Hessians that stand in for a failed Lagrangian


def resolve_hessian(requested: str, problem: OptimalControlProblem) -> str:
    """The Hessian kind used for ``problem``: ``"auto"`` becomes ``"exact"`` or ``"finite-difference"``."""
    if requested == "auto":
        return "exact" if problem.dynamics_hessian is not None else "finite-difference"
    if requested == "exact" and problem.dynamics_hessian is None:
        raise InvalidOptionError(
            "options.hessian='exact' needs problem.dynamics_hessian; use hessian='auto' (finite differences of "
            "the Jacobians) or 'gauss-newton'"
        )
    return requested


def cost_blocks(problem: OptimalControlProblem) -> np.ndarray:
    """Gauss-Newton stage blocks (N, nx+nu, nx+nu): :math:`\\mathrm{blkdiag}(2Q, 2R)` at every stage."""
    return problem.cost.stage_blocks()


def with_positive_curvature(cost: np.ndarray, lagrangian: np.ndarray) -> np.ndarray:
    r"""The Gauss-Newton blocks ``cost`` plus the positive part of the dynamics' curvature, :math:`\nabla^2 J_k +
    [H_k - \nabla^2 J_k]_+` with :math:`H_k` the ``lagrangian`` blocks and :math:`[M]_+` the eigenvalues of
    :math:`M` clipped at zero: positive semidefinite like Gauss-Newton, and curved at least as much."""
    w, V = np.linalg.eigh(lagrangian - cost)
    return cost + (V * np.maximum(w, 0.0)[:, None, :]) @ np.swapaxes(V, 1, 2)


def _multiplier_gradient(A: np.ndarray, B: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """:math:`[A^\\top \\lambda; B^\\top \\lambda]` per row, shape (n, nx+nu)."""
    return np.concatenate([np.einsum("kij,ki->kj", A, lam), np.einsum("kij,ki->kj", B, lam)], axis=1)


def _perturbed_points(X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward-difference points of every (perturbed variable j, stage k), rows j-major, shape
    (ns N, ns), and the actual increments after rounding (N, ns), for an exact divisor."""
    N, ns = X.shape[0], X.shape[1] + U.shape[1]
    V = np.concatenate([X, U], axis=1)
    step = _FD_STEP * np.maximum(1.0, np.abs(V))  # (N, ns)
    Vp = np.broadcast_to(V, (ns, N, ns)).copy()
    Vp[np.arange(ns), :, np.arange(ns)] += step.T
    h = (Vp[np.arange(ns), :, np.arange(ns)] - V.T).T  # (N, ns)
    return Vp.reshape(ns * N, ns), h


def jacobians_with_differences(problem: OptimalControlProblem, X: np.ndarray, U: np.ndarray):
    """The dynamics Jacobians at the stage points ``X`` (N, nx), ``U`` (N, nu) and at their
    forward-difference points, in *one* call of ``problem.dynamics_jacobians`` (a vectorized
    callback costs about the same for N or (1 + nx + nu) N rows).

    Returns ``(A, B, differences)``; ``differences`` goes to :func:`finite_difference_dynamics_hessian`.
    """
    N, nx = X.shape
    Vp, h = _perturbed_points(X, U)
    A_all, B_all = problem.dynamics_jacobians(np.concatenate([X, Vp[:, :nx]]), np.concatenate([U, Vp[:, nx:]]))
    A_all, B_all = np.asarray(A_all), np.asarray(B_all)
    return A_all[:N], B_all[:N], (A_all[N:], B_all[N:], h)


def finite_difference_dynamics_hessian(
    problem: OptimalControlProblem, X: np.ndarray, U: np.ndarray, lam: np.ndarray, A: np.ndarray, B: np.ndarray, *,
    differences: tuple | None = None,
) -> np.ndarray:
    r"""Forward-difference :math:`\nabla^2 (\lambda_{k+1}^\top F)(x_k, u_k)`, shape (N, nx+nu, nx+nu).

    ``X`` (N, nx) and ``U`` (N, nu) are the stage points, ``lam`` (N, nx) the multipliers
    :math:`\lambda_{k+1}`, ``A``, ``B`` the Jacobians at the stage points; ``differences``, the
    Jacobians at the difference points from :func:`jacobians_with_differences` (evaluated here
    when None).
    """
    N, nx, nu = X.shape[0], X.shape[1], U.shape[1]
    ns = nx + nu
    if differences is None:
        Vp, h = _perturbed_points(X, U)
        Ap, Bp = problem.dynamics_jacobians(Vp[:, :nx], Vp[:, nx:])
    else:
        Ap, Bp, h = differences
    g0 = _multiplier_gradient(A, B, lam)  # (N, ns)
    gp = _multiplier_gradient(np.asarray(Ap), np.asarray(Bp), np.tile(lam, (ns, 1))).reshape(ns, N, ns)
    H = np.transpose(gp - g0[None], (1, 2, 0)) / h[:, None, :]  # H[k, i, j] = d g_i / d v_j
    return 0.5 * (H + np.swapaxes(H, 1, 2))


def lagrangian_blocks(
    kind: str, problem: OptimalControlProblem, X: np.ndarray, U: np.ndarray, lam: np.ndarray, *,
    A: np.ndarray, B: np.ndarray, differences: tuple | None = None,
) -> np.ndarray:
    """Stage blocks (N, nx+nu, nx+nu) of the QP Hessian of the given ``kind``.

    Parameters
    ----------
    kind : {"exact", "finite-difference", "gauss-newton"}
    problem : OptimalControlProblem
    X, U : ndarray
        Iterate, shapes (N+1, nx) and (N, nu).
    lam : ndarray, shape (N+1, nx)
        Multipliers of :math:`x_0 = \\hat x_0` and of the dynamics.
    A, B : ndarray
        Dynamics Jacobians at the iterate (used by ``"finite-difference"``).
    differences : tuple, optional
        Jacobians at the difference points (:func:`jacobians_with_differences`), if evaluated already.
    """
    blocks = cost_blocks(problem)
    if kind == "exact":
        return blocks - problem.dynamics_hessian(X[:-1], U, lam[1:])
    if kind == "finite-difference" and lam[1:].any():  # (with no multiplier the differences vanish)
        return blocks - finite_difference_dynamics_hessian(problem, X[:-1], U, lam[1:], A, B,
                                                             differences=differences)
    return blocks.copy()
