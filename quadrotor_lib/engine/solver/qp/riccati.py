r"""The Riccati recursion on the KKT system of the OCP QP, compiled with numba.

With the stage blocks :math:`H_k` (over :math:`[x_k, u_k]`), the terminal block :math:`H_N` and the
dynamics Jacobians, the KKT system of :mod:`~quadrotor_lib.engine.solver.qp` reads, stage by stage,

.. math::

    H^{xx}_k x_k + H^{xu}_k u_k + \lambda_k - A_k^\top \lambda_{k+1} = r^x_k,\quad
    H^{ux}_k x_k + H^{uu}_k u_k - B_k^\top \lambda_{k+1} = r^u_k,\quad
    H_N x_N + \lambda_N = r^x_N,

    x_0 = c_0,\qquad x_{k+1} - A_k x_k - B_k u_k = c_{k+1}.

With :math:`\lambda_k = p_k - P_k x_k`, :math:`P_N = H_N`, :math:`p_N = r^x_N`, eliminating
:math:`u_k` backwards gives :math:`G_k = H^{uu}_k + B_k^\top P_{k+1} B_k`,
:math:`S_k = H^{ux}_k + B_k^\top P_{k+1} A_k`, :math:`P_k = H^{xx}_k + A_k^\top P_{k+1} A_k - S_k^\top
G_k^{-1} S_k` (the *factorization*, :func:`factor`) and, for a right-hand side,
:math:`u_k = G_k^{-1}(g_k - S_k x_k)` with :math:`g_k = r^u_k + B_k^\top(p_{k+1} - P_{k+1} c_{k+1})`,
:math:`p_k = r^x_k + A_k^\top(p_{k+1} - P_{k+1} c_{k+1}) - S_k^\top G_k^{-1} g_k`; then the forward
pass from :math:`x_0 = c_0` (:func:`solve_kkt`), in :math:`O(N (n_x + n_u)^3)` and :math:`O(N (n_x + n_u)^2)`.
:math:`G_k = L D L^\top` without pivoting: its negative pivots count the negative eigenvalues of the
reduced Hessian (on the null space of the dynamics), so all :math:`G_k \succ 0` is the inertia test.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["add_diagonal", "factor", "ldl", "matvec", "penalty_solve", "solve_kkt"]


@njit(cache=True)
def ldl(G: np.ndarray, L: np.ndarray, D: np.ndarray, tol: float = 1e-13) -> int:
    """:math:`G = L D L^\\top` (unit lower :math:`L`, in place into ``L`` and ``D``); returns the number of
    negative pivots, or -1 when a pivot vanishes (to ``tol`` of its diagonal entry)."""
    n = G.shape[0]
    negative = 0
    for j in range(n):
        d = G[j, j]
        for m in range(j):
            d -= L[j, m] * L[j, m] * D[m]
        if abs(d) <= tol * (1.0 + abs(G[j, j])):
            return -1
        D[j] = d
        if d < 0.0:
            negative += 1
        L[j, j] = 1.0
        for i in range(j + 1, n):
            s = G[i, j]
            for m in range(j):
                s -= L[i, m] * L[j, m] * D[m]
            L[i, j] = s / d
    return negative


@njit(cache=True, inline="always")
def _ldl_solve(L, D, k, X, r):
    """``X[r]`` :math:`\\leftarrow G_k^{-1}` ``X[r]``, in place (:math:`G_k = L_k D_k L_k^\\top` of :func:`ldl`);
    inlined where it is called."""
    n = D.shape[1]
    for i in range(n):
        s = X[r, i]
        for m in range(i):
            s -= L[k, i, m] * X[r, m]
        X[r, i] = s
    for i in range(n):
        X[r, i] /= D[k, i]
    for i in range(n - 1, -1, -1):
        s = X[r, i]
        for m in range(i + 1, n):
            s -= L[k, m, i] * X[r, m]
        X[r, i] = s


@njit(cache=True, inline="always")
def _downdate(Pk, Sk, Lk, Dk, column):
    """:math:`P_k \\leftarrow P_k - S_k^\\top G_k^{-1} S_k`, symmetrized (:math:`G_k = L_k D_k L_k^\\top`),
    one column of :math:`G_k^{-1} S_k` at a time into the scratch ``column``; inlined into :func:`factor`. The
    solve is :func:`_ldl_solve`'s, operation for operation, written out on the columns of :math:`S_k` (through
    :func:`_ldl_solve` the factorization runs a third slower); keep the two in step."""
    nu, nx = Sk.shape
    for j in range(nx):
        for i in range(nu):
            s = Sk[i, j]
            for m in range(i):
                s -= Lk[i, m] * column[m]
            column[i] = s
        for i in range(nu):
            column[i] /= Dk[i]
        for i in range(nu - 1, -1, -1):
            s = column[i]
            for m in range(i + 1, nu):
                s -= Lk[m, i] * column[m]
            column[i] = s
        for i in range(nx):
            s = 0.0
            for m in range(nu):
                s += Sk[m, i] * column[m]
            Pk[i, j] -= s
    for i in range(nx):  # symmetric by construction; remove the rounding asymmetry
        for j in range(i + 1, nx):
            Pk[i, j] = Pk[j, i] = 0.5 * (Pk[i, j] + Pk[j, i])


@njit(cache=True)
def factor(H: np.ndarray, HN: np.ndarray, A: np.ndarray, B: np.ndarray):
    """Riccati factorization (module docstring) of the stage blocks ``H`` (N, nx+nu, nx+nu), terminal
    ``HN`` (nx, nx) and Jacobians ``A`` (N, nx, nx), ``B`` (N, nx, nu). Returns ``((P, S, L, D), status)``:
    ``status`` the number of negative pivots of the :math:`G_k` (0: the reduced Hessian is positive
    definite), or -1 when a :math:`G_k` is singular."""
    N, nx, nu = A.shape[0], A.shape[1], B.shape[2]
    P = np.zeros((N + 1, nx, nx))
    S = np.zeros((N, nu, nx))
    L = np.zeros((N, nu, nu))
    D = np.zeros((N, nu))
    P[N] = HN
    negative = 0
    PA = np.empty((nx, nx))
    PB = np.empty((nx, nu))
    G = np.empty((nu, nu))
    Ginv_S = np.empty(nu)
    for k in range(N - 1, -1, -1):
        Pn, Ak, Bk, Hk = P[k + 1], A[k], B[k], H[k]
        for i in range(nx):
            for j in range(nx):
                s = 0.0
                for m in range(nx):
                    s += Pn[i, m] * Ak[m, j]
                PA[i, j] = s
            for j in range(nu):
                s = 0.0
                for m in range(nx):
                    s += Pn[i, m] * Bk[m, j]
                PB[i, j] = s
        for i in range(nu):
            for j in range(nu):
                s = Hk[nx + i, nx + j]
                for m in range(nx):
                    s += Bk[m, i] * PB[m, j]
                G[i, j] = s
            for j in range(nx):
                s = Hk[nx + i, j]
                for m in range(nx):
                    s += Bk[m, i] * PA[m, j]
                S[k, i, j] = s
        count = ldl(G, L[k], D[k])
        if count < 0:
            return (P, S, L, D), -1
        negative += count
        Pk = P[k]
        Lk, Dk, Sk = L[k], D[k], S[k]
        for i in range(nx):
            for j in range(nx):
                s = Hk[i, j]
                for m in range(nx):
                    s += Ak[m, i] * PA[m, j]
                Pk[i, j] = s
        _downdate(Pk, Sk, Lk, Dk, Ginv_S)
    return (P, S, L, D), negative


@njit(cache=True)
def solve_kkt(parts, A, B, rhs):
    """Solve the KKT system (module docstring) on the factorization ``parts`` of :func:`factor` for a
    right-hand side in the KKT order of :class:`~quadrotor_lib.engine.solver.qp.kkt_system.KKTSystem`
    (stage blocks :math:`[c_k, r^x_k, r^u_k]`, then :math:`[c_N, r^x_N]`); returns the solution
    :math:`[\\lambda_k, x_k, u_k]` in that order."""
    P, S, L, D = parts
    N, nx, nu = A.shape[0], A.shape[1], B.shape[2]
    block = 2 * nx + nu
    p = np.empty((N + 1, nx))
    kff = np.empty((N, nu))
    for i in range(nx):
        p[N, i] = rhs[N * block + nx + i]
    v = np.empty(nx)
    for k in range(N - 1, -1, -1):
        o = (k + 1) * block  # c_{k+1} at o
        for i in range(nx):  # v = p_{k+1} - P_{k+1} c_{k+1}
            s = p[k + 1, i]
            for m in range(nx):
                s -= P[k + 1, i, m] * rhs[o + m]
            v[i] = s
        for i in range(nu):  # g_k, then G_k^{-1} g_k
            s = rhs[k * block + 2 * nx + i]
            for m in range(nx):
                s += B[k, m, i] * v[m]
            kff[k, i] = s
        _ldl_solve(L, D, k, kff, k)
        for i in range(nx):
            s = rhs[k * block + nx + i]
            for m in range(nx):
                s += A[k, m, i] * v[m]
            for m in range(nu):
                s -= S[k, m, i] * kff[k, m]
            p[k, i] = s
    out = np.empty(rhs.shape[0])
    for i in range(nx):
        out[nx + i] = rhs[i]
    w = np.empty((1, nu))  # one row, for _ldl_solve's (X, r) form
    for k in range(N + 1):
        o = k * block
        for i in range(nx):  # lambda_k = p_k - P_k x_k
            s = p[k, i]
            for m in range(nx):
                s -= P[k, i, m] * out[o + nx + m]
            out[o + i] = s
        if k == N:
            break
        for i in range(nu):
            s = 0.0
            for m in range(nx):
                s += S[k, i, m] * out[o + nx + m]
            w[0, i] = s
        _ldl_solve(L, D, k, w, 0)
        for i in range(nu):
            out[o + 2 * nx + i] = kff[k, i] - w[0, i]
        for i in range(nx):  # x_{k+1} = A_k x_k + B_k u_k + c_{k+1}
            s = rhs[o + block + i]
            for m in range(nx):
                s += A[k, i, m] * out[o + nx + m]
            for m in range(nu):
                s += B[k, i, m] * out[o + 2 * nx + m]
            out[o + block + nx + i] = s
    return out


@njit(cache=True)
def matvec(H, HN, A, B, v):
    """The KKT matrix of the blocks ``H``, ``HN`` and Jacobians ``A``, ``B`` times ``v`` (KKT order)."""
    N, nx, nu = A.shape[0], A.shape[1], B.shape[2]
    block, ns = 2 * nx + nu, nx + nu
    out = np.zeros(v.shape[0])
    for k in range(N + 1):
        o = k * block
        n_k = ns if k < N else nx
        for i in range(nx):  # dynamics row k: x_k (- A x_{k-1} - B u_{k-1})
            s = v[o + nx + i]
            if k > 0:
                q = o - block
                for m in range(nx):
                    s -= A[k - 1, i, m] * v[q + nx + m]
                for m in range(nu):
                    s -= B[k - 1, i, m] * v[q + 2 * nx + m]
            out[o + i] = s
        for i in range(n_k):  # stationarity on [x_k, u_k]: H_k w_k + (lambda_k on x) - [A B]^T lambda_{k+1}
            s = 0.0
            for m in range(n_k):
                s += (H[k, i, m] if k < N else HN[i, m]) * v[o + nx + m]
            if i < nx:
                s += v[o + i]
            if k < N:
                for m in range(nx):
                    s -= (A[k, m, i] if i < nx else B[k, m, i - nx]) * v[o + block + m]
            out[o + nx + i] = s
    return out


@njit(cache=True)
def add_diagonal(blocks, terminal, pos, values, nx, nu):
    """Copies of ``blocks`` and ``terminal`` with ``values`` added on the diagonal at the KKT positions ``pos``
    (stage blocks of :math:`2 n_x + n_u` positions, :math:`[\\lambda_k, x_k, u_k]`)."""
    out_b, out_t = blocks.copy(), terminal.copy()
    block, N = 2 * nx + nu, blocks.shape[0]
    for r in range(pos.shape[0]):
        k, j = pos[r] // block, pos[r] % block - nx
        if k < N:
            out_b[k, j, j] += values[r]
        else:
            out_t[j, j] += values[r]
    return out_b, out_t


@njit(cache=True)
def penalty_solve(parts, dynamics, base, fixed, limits):
    """Solves on the factorization ``parts`` (of a matrix with the penalty :math:`\\delta` at the positions
    ``pos``) with the right-hand side ``base`` plus :math:`\\delta t` there, correcting the targets
    :math:`t \\leftarrow t + (v - x_{pos})` until :math:`x_{pos}` meets the values :math:`v` to ``tol``.
    ``fixed``: ``(pos, values, first targets)``; ``limits``: ``(penalty, tol, passes)``. Returns
    ``(converged, x, t)``."""
    pos, values, t = fixed
    penalty, tol, passes = limits
    t = t.copy()
    x = base.copy()
    for _ in range(passes):
        rhs = base.copy()
        for i in range(pos.shape[0]):
            rhs[pos[i]] += penalty * t[i]
        x = solve_kkt(parts, dynamics[0], dynamics[1], rhs)
        worst = 0.0
        for i in range(pos.shape[0]):
            worst = max(worst, abs(values[i] - x[pos[i]]))
        if worst <= tol:
            return True, x, t
        for i in range(pos.shape[0]):
            t[i] += values[i] - x[pos[i]]
    return False, x, t
