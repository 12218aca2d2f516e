r"""A primal-dual interior-point method on the Riccati recursion: :class:`InteriorPointSolver`.

For the QP of :mod:`~quadrotor_lib.engine.solver.qp.interface`, with a slack :math:`t_r \ge 0` per bound row
(:math:`\sigma_r d_{v_r} - s_r + t_r = g_r`, :math:`s_r = 0` on a hard row), multipliers
:math:`z_r \ge 0` and, on a soft row, :math:`y_r = \rho - z_r \ge 0` for :math:`s_r \ge 0`, Mehrotra's
predictor-corrector method (Nocedal & Wright, 2006, Alg. 16.4) solves the perturbed KKT conditions
:math:`z_r t_r = y_r s_r = \mu \to 0`. Eliminating :math:`\Delta t, \Delta s, \Delta z` leaves the KKT
system of the QP with the diagonal :math:`\Sigma_v = \sum_{r: v_r = v} W_r`,
:math:`W_r = (t_r/z_r + s_r/y_r)^{-1}`, added to :math:`H`: bounds on single variables keep the stage
structure, so each iteration is one Riccati factorization (:mod:`~quadrotor_lib.engine.solver.qp.riccati`) and
two solves, whatever the number of active rows. The whole loop is compiled with numba.

It needs the QP convex on the null space of the dynamics (every :math:`G_k \succ 0`: the callers pass
only such QPs, so a negative pivot counts as rounding; a vanishing one stops ``FAILED``), and it does not
tell an infeasible QP from a hard one: past ``max_iterations`` it stops ``NOT_SETTLED`` and a cascade
hands the QP to the next method. Converged means the primal residuals below ``tol`` times the data's
scale, stationarity below ``tol`` times the multipliers' and :math:`\mu` below ``tol`` times the data's.
Near the solution the barrier terms :math:`W_r` of the active rows grow without bound and can make the
factorization singular before ``tol`` is met (the soft rows of a price :math:`\rho = 10^5` do): the method then
returns its last iterate when it meets ``ACCEPTABLE_TOL`` in the same measures (``SOLVED``, the reason says
"acceptable"; a cascade polishes it with the active-set method), and ``FAILED`` otherwise.
The loop does not read the clock: ``time_limit`` bounds it only through ``max_iterations``.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import NamedTuple

import numpy as np
from numba import njit

from .interface import QPData, QPEffort, QPSolution, QPSolver
from .riccati import add_diagonal, factor, matvec, solve_kkt
from .status import QPStatus

__all__ = ["DEFAULT_ITERATIONS", "InteriorPointSolver", "Limits", "Rows"]

DEFAULT_ITERATIONS = 50  # iterations before a cascade hands the QP on
_STEP_TO_BOUNDARY = 0.995  # fraction of the largest step that keeps t, z, s, y positive
_CONVERGED, _NOT_CONVERGED, _SINGULAR, _ACCEPTABLE = 0, 1, 2, 3
ACCEPTABLE_TOL = 1e-9  # a singular KKT matrix at an iterate this close ends the method with that iterate


class Rows(NamedTuple):
    """The bound rows: KKT positions of their variables, signs, gaps and soft flags."""

    pos: np.ndarray
    sign: np.ndarray
    gaps: np.ndarray
    soft: np.ndarray


class Limits(NamedTuple):
    """The relative tolerance, the acceptable one (module docstring) and the iteration limit."""

    tol: float
    acceptable: float
    max_iterations: int


class InteriorPointSolver(QPSolver):
    """Mehrotra's interior-point method on the structured QP (module docstring), at most ``max_iterations``
    iterations, to the relative tolerance ``tol`` (``acceptable_tol`` where the KKT matrix turns singular)."""

    name = "interior-point"

    def __init__(self, max_iterations: int = DEFAULT_ITERATIONS, tol: float = 1e-11,
                 acceptable_tol: float = ACCEPTABLE_TOL) -> None:
        self.max_iterations, self.tol, self.acceptable_tol = int(max_iterations), float(tol), float(acceptable_tol)

    def solve(self, data: QPData) -> QPSolution:
        t0 = time.perf_counter()
        qp = data.qp
        if qp.bound_soft.any() and not data.soft_price > 0.0:
            return QPSolution(QPStatus.FAILED, "interior point: soft rows need a positive price", method=self.name,
                              rows=qp.n_bounds).timed(time.perf_counter() - t0)
        kkt = qp.kkt
        m = kkt.assemble(data.hessian, data.jacobian)
        base = kkt.stacked(-data.gradient, data.rhs)
        rows = Rows(kkt.pos_w[qp.bound_var], qp.bound_sign, data.gaps, qp.bound_soft)
        x, (t, z, s, _), code, it = _mehrotra(m, base, kkt.pos_lam, rows, float(data.soft_price),
                                              Limits(self.tol, self.acceptable_tol, self.max_iterations))
        out = QPSolution(QPStatus.SOLVED, "interior point converged", method=self.name, rows=qp.n_bounds,
                         effort=QPEffort(kkt_solves=it))
        if code in (_CONVERGED, _ACCEPTABLE):
            if code == _ACCEPTABLE:
                out = replace(out, reason="interior point acceptable (singular KKT matrix at the last iterate)")
            out = replace(out, step=x[kkt.pos_w], lam=x[kkt.pos_lam].reshape(qp.N + 1, qp.nx), z=z,
                          slack=s[qp.bound_soft], active=z > t)
            reason = data.curvature(out.step)
            if reason is not None:
                out = out.rejected(f"{out.reason} (rejected: {reason})")
        elif code == _SINGULAR:
            out = replace(out, status=QPStatus.FAILED, reason="interior point: singular KKT matrix")
        else:
            out = replace(out, status=QPStatus.NOT_SETTLED, reason=f"interior point not converged in {it} iterations",
                          active=z > t)
        return out.timed(time.perf_counter() - t0)


@njit(cache=True)
def _largest_step(v, dv):
    """The largest :math:`\\alpha` with :math:`v + \\alpha\\,dv \\ge 0` (infinite when no part decreases)."""
    alpha = np.inf
    for i in range(v.shape[0]):
        if dv[i] < 0.0:
            alpha = min(alpha, -v[i] / dv[i])
    return alpha


@njit(cache=True)
def _direction(parts, dynamics, residuals, rows, iterate, W):
    """Newton direction of the perturbed KKT conditions, on the factorization ``parts`` of :math:`K + \\Sigma`:
    ``residuals`` ``(r, rp, rc, rcs)`` (stationarity and dynamics, bound rows, and the complementarity
    targets of :math:`z t` and, on soft rows, :math:`y s`), the bound :class:`Rows` ``rows``, ``iterate``
    ``(t, z, s, y)``. Returns ``(dx, (dt, dz, ds, dy))``."""
    r, rp, rc, rcs = residuals
    pos, sign, soft = rows.pos, rows.sign, rows.soft
    t, z, s, y = iterate
    m = pos.shape[0]
    rhs = -r
    e = np.empty(m)
    for i in range(m):
        e[i] = rp[i] - rc[i] / z[i] + (rcs[i] / y[i] if soft[i] else 0.0)
        rhs[pos[i]] -= sign[i] * W[i] * e[i]
    dx = solve_kkt(parts, dynamics[0], dynamics[1], rhs)
    dz, dt, ds, dy = np.empty(m), np.empty(m), np.zeros(m), np.zeros(m)
    for i in range(m):
        dz[i] = W[i] * (sign[i] * dx[pos[i]] + e[i])
        dt[i] = (-rc[i] - t[i] * dz[i]) / z[i]
        if soft[i]:
            ds[i] = (s[i] * dz[i] - rcs[i]) / y[i]
            dy[i] = -dz[i]
    return dx, (dt, dz, ds, dy)


@njit(cache=True)
def _step_length(iterate, direction):
    """The largest :math:`\\alpha` that keeps every part of ``iterate`` non-negative along ``direction``."""
    alpha = np.inf
    for j in range(4):
        alpha = min(alpha, _largest_step(iterate[j], direction[j]))
    return alpha


@njit(cache=True)
def _complementarity_sum(iterate, direction, alpha):
    """:math:`\\sum_r (z_r t_r) + \\sum_r (y_r s_r)` at ``iterate`` ``(t, z, s, y)`` plus ``alpha`` times
    ``direction`` (``None``: at ``iterate`` itself, ``alpha`` unused), each sum in row order."""
    t, z, s, y = iterate
    total_zt, total_ys = 0.0, 0.0
    if direction is None:
        for i in range(t.shape[0]):
            total_zt += z[i] * t[i]
            total_ys += y[i] * s[i]
    else:
        dt, dz, ds, dy = direction
        for i in range(t.shape[0]):
            total_zt += (z[i] + alpha * dz[i]) * (t[i] + alpha * dt[i])
            total_ys += (y[i] + alpha * dy[i]) * (s[i] + alpha * ds[i])
    return total_zt + total_ys


@njit(cache=True)
def _start(gaps, soft, rho):
    """Slacks and multipliers of the first iterate ``(t, z, s, y)``: :math:`z = 1` (at most :math:`\\rho/2`
    on soft rows), :math:`s = 1` on soft rows, :math:`t = \\max(g + s, 1)`."""
    m = gaps.shape[0]
    z, t, s, y = np.ones(m), np.empty(m), np.zeros(m), np.zeros(m)
    for i in range(m):
        if soft[i]:
            z[i] = min(1.0, 0.5 * rho)
            y[i] = rho - z[i]
            s[i] = 1.0
        t[i] = max(gaps[i] + s[i], 1.0)
    return t, z, s, y


@njit(cache=True)
def _residuals(matrix, base, x, rows, iterate):
    """Stationarity and dynamics residual (KKT order) and bound-row residual of ``(x, iterate)``."""
    pos, sign, gaps = rows.pos, rows.sign, rows.gaps
    t, z, s, _ = iterate
    r = matvec(matrix.blocks, matrix.terminal, matrix.A, matrix.B, x) - base
    rp = np.empty(pos.shape[0])
    for i in range(pos.shape[0]):
        r[pos[i]] += sign[i] * z[i]
        rp[i] = sign[i] * x[pos[i]] - s[i] + t[i] - gaps[i]
    return r, rp


@njit(cache=True, error_model="numpy")  # numpy's division: a vanishing t/z makes W inf (then singular), not an error
def _mehrotra(matrix, base, lam_pos, rows, rho, limits):
    """The method of the module docstring on the :class:`~.kkt_system.KKTMatrix` ``matrix`` with right-hand
    side ``base`` and the bound :class:`Rows` ``rows`` (``lam_pos``: the KKT positions of the multipliers
    :math:`\\lambda`), the :class:`Limits` ``limits``. Returns
    ``(x, (t, z, s, y), code, iterations)``, ``x`` in KKT order. Converged: residuals below ``tol`` times the
    scale of the data (primal) or of the multipliers (dual), and :math:`\\mu` below ``tol`` times the data's."""
    blocks, terminal, A, B = matrix.blocks, matrix.terminal, matrix.A, matrix.B
    pos, gaps, soft = rows.pos, rows.gaps, rows.soft
    tol, acceptable, max_iterations = limits.tol, limits.acceptable, limits.max_iterations
    m = pos.shape[0]
    x = np.zeros(base.shape[0])
    t, z, s, y = _start(gaps, soft, rho)
    n_c = max(m + int(soft.sum()), 1)
    scale_q = 1.0 + np.abs(base).max()
    scale_p = 1.0 + (np.abs(gaps).max() if m else 0.0)
    for it in range(1, max_iterations + 1):
        r, rp = _residuals(matrix, base, x, rows, (t, z, s, y))
        mu = _complementarity_sum((t, z, s, y), None, 0.0) / n_c  # loops, not np.dot: BLAS's kernel depends on the CPU
        scale_d = max(scale_q, np.abs(x[lam_pos]).max() + 1.0, (z.max() if m else 0.0) + 1.0)
        stationarity = r.copy()
        stationarity[lam_pos] = 0.0  # the rows of C d - b, tested against the data's scale
        worst = (np.abs(stationarity).max(), np.abs(r[lam_pos]).max(), np.abs(rp).max() if m else 0.0)
        if (worst[0] <= tol * scale_d and worst[1] <= tol * scale_q and (m == 0 or worst[2] <= tol * scale_p)
                and mu <= tol * scale_q):
            return x, (t, z, s, y), _CONVERGED, it - 1
        near = (worst[0] <= acceptable * scale_d and worst[1] <= acceptable * scale_q
                and (m == 0 or worst[2] <= acceptable * scale_p) and mu <= acceptable * scale_q)
        W = np.empty(m)
        for i in range(m):
            W[i] = 1.0 / (t[i] / z[i] + (s[i] / y[i] if soft[i] else 0.0))
        parts, negative = factor(*add_diagonal(blocks, terminal, pos, W, A.shape[1], B.shape[2]), A, B)
        if negative < 0:  # a vanishing pivot (negative ones are rounding: the caller's QPs are convex)
            return x, (t, z, s, y), _ACCEPTABLE if near else _SINGULAR, it
        iterate = (t, z, s, y)
        dx, step = _direction(parts, (A, B), (r, rp, z * t, y * s), rows, iterate, W)
        alpha = min(1.0, _step_length(iterate, step))
        mu_aff = _complementarity_sum(iterate, step, alpha) / n_c
        sigma_mu = (mu_aff / mu) ** 3 * mu if mu > 0.0 else 0.0  # Mehrotra's centering times mu
        dt, dz, ds, dy = step
        rc, rcs = np.empty(m), np.empty(m)
        for i in range(m):
            rc[i] = z[i] * t[i] + dz[i] * dt[i] - sigma_mu
            rcs[i] = (y[i] * s[i] + dy[i] * ds[i] - sigma_mu) * soft[i]
        dx, step = _direction(parts, (A, B), (r, rp, rc, rcs), rows, iterate, W)
        alpha = min(1.0, _STEP_TO_BOUNDARY * _step_length(iterate, step))
        dt, dz, ds, dy = step
        x, t, z, s, y = x + alpha * dx, t + alpha * dt, z + alpha * dz, s + alpha * ds, y + alpha * dy
    return x, (t, z, s, y), _NOT_CONVERGED, max_iterations
