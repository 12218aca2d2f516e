r"""Inertia test and sparsity-preserving convexification of the OCP QP (Verschueren et al., 2017).

The QP Hessian of a Lagrangian (exact or finite differences) has stage blocks
:math:`H_k` that may be indefinite while the QP is convex on the null space of the
dynamics. An interior-point backend such as Clarabel needs a positive semidefinite
:math:`P`, so the blocks are rewritten without changing the QP on its feasible set.
For any symmetric :math:`P_k`, adding :math:`\tfrac12 d_{x_{k+1}}^\top P_{k+1} d_{x_{k+1}}`
to stage :math:`k` (with :math:`d_{x_{k+1}} = A_k d_{x_k} + B_k d_{u_k} + b_{k+1}`
substituted) and subtracting it from stage :math:`k+1` leaves the objective unchanged
wherever the dynamics hold. The backward (Riccati) recursion

.. math::

    P_N = H_N,\qquad
    M_k = H_k + [A_k\ B_k]^\top P_{k+1} [A_k\ B_k]
        = \begin{bmatrix} M^{xx}_k & M^{xu}_k \\ M^{ux}_k & M^{uu}_k \end{bmatrix},\qquad
    P_k = M^{xx}_k - M^{xu}_k (M^{uu}_k)^{-1} M^{ux}_k

gives the blocks :math:`\tilde H_k = M_k - \mathrm{blkdiag}(P_k, 0) \succeq 0`,
:math:`\tilde H_N = 0`, and the gradient :math:`\tilde q_k = q_k + [A_k\ B_k]^\top
P_{k+1} b_{k+1}`, *provided every* :math:`M^{uu}_k \succ 0` -- which is exactly the
condition that the reduced Hessian is positive definite on the dynamics null space (the
*inertia test* IPOPT reads from its factorization). The primal solution is the same as
that of the original QP; the dynamics multipliers map back by
:math:`\lambda_k = \tilde\lambda_k - P_k d_{x_k}` (bound multipliers are unchanged).

**Inertia tests** (:class:`ActiveSetInertia`): the pivots of the compiled Riccati factorization answer
the same question before this recursion runs, and, with the bound rows a QP solution holds active
added to the dynamics, the second-order condition of that solution;
:mod:`~quadrotor_lib.engine.solver.sqp.hessian_policy` uses them for IPOPT's inertia correction :math:`H + \delta I`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from numba import njit

from .kkt_system import KKTMatrix, kkt_positions
from .riccati import ldl

__all__ = ["ActiveSetInertia", "Convexified", "convexify", "has_negative_eigenvalue", "shifted"]

_NO_FIXED = np.zeros(0, dtype=np.intp)
_CLEAR_PIVOT = 1e-8  # an LDL pivot within this share of its diagonal entry leaves the sign to the eigenvalues


@njit(cache=True)
def _pivot_signs(blocks: np.ndarray) -> np.ndarray:
    """Per block: the number of negative pivots of its :math:`L D L^\\top` (no pivoting; by Sylvester's law of
    inertia, of negative eigenvalues), or -1 at a pivot within ``_CLEAR_PIVOT`` of zero (too small to tell)."""
    n = blocks.shape[1]
    out = np.empty(blocks.shape[0], dtype=np.int64)
    L, D = np.empty((n, n)), np.empty(n)
    for b in range(blocks.shape[0]):
        out[b] = ldl(blocks[b], L, D, _CLEAR_PIVOT)
    return out


def has_negative_eigenvalue(blocks: np.ndarray) -> bool:
    """Whether a symmetric block of ``blocks`` (n, m, m) has a negative eigenvalue: read from the pivots of its
    :math:`L D L^\\top` (Sylvester's law of inertia), by ``numpy.linalg.eigvalsh`` for the blocks whose pivots
    cannot tell (a pivot near zero). Where the two differ, ``eigvalsh``'s answer is an eigenvalue within rounding
    of zero."""
    blocks = np.ascontiguousarray(blocks, dtype=float)
    negative = _pivot_signs(blocks)
    if (negative > 0).any():
        return True
    unclear = negative < 0
    return bool(unclear.any() and np.linalg.eigvalsh(blocks[unclear])[:, 0].min() < 0.0)


@dataclass
class Convexified:
    """Convexified stage blocks, the cost-to-go matrices and the gradient correction."""

    blocks: np.ndarray  # (N, nx+nu, nx+nu), PSD
    terminal: np.ndarray  # (nx, nx), zero
    cost_to_go: np.ndarray  # (N+1, nx, nx): P_0..P_N
    gradient_shift: np.ndarray  # (N, nx+nu): [A B]^T P_{k+1} b_{k+1}

    def multipliers(self, lam_tilde: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """Dynamics multipliers of the original QP, :math:`\\tilde\\lambda_k - P_k d_{x_k}`, shape (N+1, nx)."""
        return lam_tilde - np.einsum("kij,kj->ki", self.cost_to_go, dx)


def convexify(
    blocks: np.ndarray, terminal: np.ndarray, A: np.ndarray, B: np.ndarray, b_dyn: np.ndarray, rel_tol: float = 1e-10
) -> Convexified | None:
    """Run the recursion of the module docstring; None when the inertia test fails.

    Parameters
    ----------
    blocks : ndarray, shape (N, nx+nu, nx+nu)
        Stage blocks :math:`H_k` (with any :math:`\\delta I` already added).
    terminal : ndarray, shape (nx, nx)
        Terminal block :math:`H_N`.
    A, B : ndarray, shapes (N, nx, nx) and (N, nx, nu)
        Dynamics Jacobians.
    b_dyn : ndarray, shape (N, nx)
        Right-hand sides :math:`b_{k+1}` of the linearized dynamics rows.
    rel_tol : float
        :math:`M^{uu}_k` passes when its smallest eigenvalue exceeds ``rel_tol`` times
        :math:`1 + \\|M^{uu}_k\\|_\\infty`.
    """
    N, ns, _ = blocks.shape
    nx = terminal.shape[0]
    AB = np.concatenate([A, B], axis=2)  # (N, nx, ns)
    out = np.empty_like(blocks)
    P_all = np.empty((N + 1, nx, nx))
    P = 0.5 * (terminal + terminal.T)
    P_all[N] = P
    for k in range(N - 1, -1, -1):
        ABk = AB[k]
        M = blocks[k] + ABk.T @ P @ ABk
        Muu = M[nx:, nx:]
        min_eig = float(np.linalg.eigvalsh(Muu)[0]) if ns - nx > 1 else float(Muu[0, 0])
        if min_eig <= rel_tol * (1.0 + np.abs(Muu).max()):
            return None
        K = M[nx:, :nx] / min_eig if ns - nx == 1 else np.linalg.solve(Muu, M[nx:, :nx])  # Muu^{-1} Mux
        P = M[:nx, :nx] - M[:nx, nx:] @ K
        P = 0.5 * (P + P.T)
        M[:nx, :nx] -= P
        out[k] = M
        P_all[k] = P
    shift = np.einsum("kji,kjl,kl->ki", AB, P_all[1:], b_dyn)
    return Convexified(out, np.zeros((nx, nx)), P_all, shift)


def shifted(blocks: np.ndarray, terminal: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Stage and terminal blocks plus :math:`\\delta I` (the same arrays when :math:`\\delta = 0`)."""
    if delta == 0.0:
        return blocks, terminal
    return blocks + delta * np.eye(blocks.shape[1]), terminal + delta * np.eye(terminal.shape[0])


class ActiveSetInertia:
    r"""Inertia test of :math:`H + \delta I` on the null space of the dynamics *and* of the fixed variables.

    The second-order condition of a QP solution (a strict local minimizer) asks for a positive
    definite Hessian only on the directions that keep the active bound rows at their bounds,
    :math:`\{d : C d = 0,\ d_j = 0\ (j \in \mathcal F)\}`. The Riccati recursion of
    :mod:`~quadrotor_lib.engine.solver.qp.riccati` eliminates the dynamics stage by stage; its pivots :math:`G_k`
    are all positive exactly when the Hessian is positive definite on their null space. The fixed
    variables enter with the penalty :math:`\sigma = 10^6 (1 + \max_j |H_{jj}|)` on the diagonal, the
    scale with which :mod:`~quadrotor_lib.engine.solver.qp.kkt_system` fixes variables, which restricts the test to
    the directions with :math:`d_j = 0` (a direction of negative curvature there keeps its sign for any
    :math:`\sigma`).

    The fixed variables play the part of IPOPT's barrier term :math:`\Sigma = Z S^{-1}` on the
    bounds it sees active. Without them, an optimum whose Hessian is indefinite only along an
    active bound (a saturated force, a cart at the end of its track) would be corrected at every
    iteration, and converge linearly.

    Parameters
    ----------
    blocks : ndarray, shape (N, nx+nu, nx+nu)
        Stage blocks :math:`H_k`.
    terminal : ndarray, shape (nx, nx)
        Terminal block :math:`H_N`.
    A, B : ndarray, shapes (N, nx, nx) and (N, nx, nu)
        Dynamics Jacobians.
    fixed : ndarray of int, optional
        Indices in :math:`w` of the fixed variables (default none: the dynamics null space alone).
        :meth:`on` and :meth:`shifted` give the test of another fixed set or of :math:`H + \delta I`.
    """

    def __init__(self, blocks: np.ndarray, terminal: np.ndarray, A: np.ndarray, B: np.ndarray,
                 fixed: np.ndarray = _NO_FIXED) -> None:
        self.matrix = KKTMatrix(*(np.ascontiguousarray(a) for a in (blocks, terminal, A, B)))
        self.scale = self.matrix.penalty()
        self.fixed, self.delta = np.asarray(fixed, dtype=np.intp), 0.0

    def on(self, fixed: np.ndarray) -> ActiveSetInertia:
        """The same test with the variables ``fixed`` (indices in :math:`w`) instead."""
        other = copy.copy(self)
        other.fixed = np.asarray(fixed, dtype=np.intp)
        return other

    def shifted(self, delta: float) -> ActiveSetInertia:
        """The test of :math:`H + \\delta I` (on top of this one's shift)."""
        other = copy.copy(self)
        other.delta = self.delta + delta
        return other

    def positive(self, delta: float = 0.0) -> bool:
        r"""True when every pivot of the Riccati recursion of :math:`H + \delta I` (fixed variables
        penalized) is positive: the reduced Hessian is positive definite."""
        m = self.matrix
        nx, nu = m.B.shape[1], m.B.shape[2]
        shift = self.delta + delta
        if shift:
            m = KKTMatrix(m.blocks + shift * np.eye(nx + nu), m.terminal + shift * np.eye(nx), m.A, m.B)
        return m.factor(kkt_positions(self.fixed, nx, nu), self.scale).negative == 0
