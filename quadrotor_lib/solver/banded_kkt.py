r"""The banded KKT algebra of the OCP QP: assembly, LU factorization, solves with fixed variables.

Ordered stage by stage, :math:`[\lambda_k, x_k, u_k]`, the KKT matrix

.. math::

    K = \begin{bmatrix} H & C^\top \\ C & 0 \end{bmatrix}

of :mod:`~quadrotor_lib.solver.qp` is banded with half-bandwidth :math:`2 n_x + n_u - 1`, so a banded
LU (LAPACK ``gbtrf``) costs :math:`O(N (2 n_x + n_u)^3)`. Variables held at a value (the active
bound rows of :mod:`~quadrotor_lib.solver.active_set`) get a penalty :math:`\delta (w_j - t_j)^2/2`,
:math:`\delta = 10^6 (1 + \max_j |H_{jj}|)`, whose targets :math:`t_j` are corrected until
:math:`w_j` meets its value (the method of multipliers): the band is kept, and a degenerate but
consistent fixed set stays regular. A solve that only adds up to ``max_updates`` fixed variables
to a factored set reuses the factorization through a Schur complement on the added ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.blas import dgbmv
from scipy.linalg.lapack import dgbtrf, dgbtrs

from .qp import OCPQP

__all__ = ["FIX_PENALTY", "BandedKKT", "KKTFactor", "banded_kkt", "determined_rows", "residual_test"]

FIX_PENALTY = 1e6  # fixed variables are held by this times 1 + max |H_jj| (also the inertia test's weight)


@dataclass
class KKTFactor:
    """Banded LU of the KKT matrix with ``penalty`` on the diagonal at the positions ``fixed``."""

    lu: np.ndarray
    piv: np.ndarray
    fixed: np.ndarray
    mask: np.ndarray  # fixed, as a mask over the KKT positions
    penalty: float

    def apply(self, rhs: np.ndarray) -> np.ndarray:
        """:math:`M^{-1}` rhs (one or several right-hand sides) by LAPACK ``gbtrs``."""
        kl = (self.lu.shape[0] - 1) // 3
        return dgbtrs(self.lu, kl, kl, rhs, self.piv)[0]


class BandedKKT:
    """Banded storage of the KKT matrix of an :class:`~quadrotor_lib.solver.qp.OCPQP` (module docstring).

    Built once per QP structure; :meth:`assemble` fills the band from the value arrays of the Hessian
    and of the equality Jacobian, :meth:`solve` fixes variables and solves.
    """

    max_updates = 12  # added fixed variables up to which a solve reuses the last factorization
    refinements = 6  # corrections of the penalty targets before a fixed set counts as inconsistent

    def __init__(self, qp: OCPQP) -> None:
        N, nx, nu = qp.N, qp.nx, qp.nu
        block = 2 * nx + nu
        self.pos_w = np.empty(qp.n_w, dtype=np.intp)
        self.pos_w[qp.x_idx] = (np.arange(N + 1) * block)[:, None] + nx + np.arange(nx)
        self.pos_w[qp.u_idx] = (np.arange(N) * block)[:, None] + 2 * nx + np.arange(nu)
        self.pos_lam = ((np.arange(N + 1) * block)[:, None] + np.arange(nx)).ravel()
        self.n = N * block + 2 * nx
        self.n_w = qp.n_w
        # structure of the Hessian and Jacobian OCPQP assembles (their values follow it)
        Hc = qp.hessian_csc(np.ones(qp.hessian_nnz)).tocoo()
        Cc = qp.constraint_jacobian(np.ones((N, nx, nx)), np.ones((N, nx, nu))).tocoo()
        self._sizes = (Hc.nnz, Cc.nnz)
        rows = np.concatenate([self.pos_w[Hc.row], self.pos_lam[Cc.row], self.pos_w[Cc.col]])
        cols = np.concatenate([self.pos_w[Hc.col], self.pos_w[Cc.col], self.pos_lam[Cc.row]])
        self.kl = self.ku = int(np.abs(rows - cols).max())  # bandwidths from the actual sparsity
        self.width = 2 * self.kl + self.ku + 1  # LAPACK gbtrf layout: kl extra rows for the LU fill
        # flat index of entry (r, c) in the band, ab[kl + ku + r - c, c] = a[r, c], column by column
        self._flat = cols * self.width + (self.kl + self.ku + rows - cols)

    def assemble(self, H: np.ndarray, C: np.ndarray) -> np.ndarray:
        """Band of :math:`[H, C^T; C, 0]` in the layout of LAPACK ``gbtrf`` (Fortran order), from the value
        arrays of :meth:`~quadrotor_lib.solver.qp.OCPQP.hessian_values` and
        :meth:`~quadrotor_lib.solver.qp.OCPQP.constraint_values`."""
        if np.shape(H) != (self._sizes[0],) or np.shape(C) != (self._sizes[1],):
            raise ValueError(f"H and C must be value arrays of OCPQP's structure, shapes ({self._sizes[0]},) and "
                             f"({self._sizes[1]},), got {np.shape(H)} and {np.shape(C)}")
        band = np.zeros(self.width * self.n)
        band[self._flat] = np.concatenate([H, C, C])
        return band.reshape(self.n, self.width).T

    def matvec_band(self, band: np.ndarray) -> np.ndarray:
        """The rows of ``band`` (:meth:`assemble`) that BLAS ``gbmv`` reads, in Fortran order (one copy)."""
        return np.asfortranarray(band[self.kl :])

    def matvec(self, band: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The KKT matrix (``band`` of :meth:`matvec_band`) times ``x``, by BLAS ``gbmv``."""
        if self.n >= self.kl + self.ku + 1:
            return dgbmv(self.n, self.n, self.kl, self.ku, 1.0, band, x)
        dense = np.zeros((self.n, self.n))  # a system smaller than its band (the wrapper refuses it)
        for t in range(self.kl + self.ku + 1):
            c = np.arange(max(0, t - self.ku), min(self.n, self.n + t - self.ku))
            dense[c + self.ku - t, c] = band[t, c]
        return dense @ x

    def factor(self, band: np.ndarray, pos: np.ndarray, penalty: float) -> KKTFactor:
        """Banded LU of the matrix with ``penalty`` added on the diagonal at the (sorted) KKT positions ``pos``;
        :class:`numpy.linalg.LinAlgError` when it is singular."""
        ab = band.copy(order="F")  # the layout LAPACK works in, so f2py does not copy again
        ab[self.kl + self.ku, pos] += penalty
        lu, piv, info = dgbtrf(ab, self.kl, self.ku, overwrite_ab=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"KKT matrix singular (gbtrf info {info})")
        mask = np.zeros(self.n, dtype=bool)
        mask[pos] = True
        return KKTFactor(lu, piv, pos, mask, penalty)

    def penalty(self, band: np.ndarray) -> float:
        """Weight :math:`\\delta = 10^6 (1 + \\max_j |H_{jj}|)` that holds the fixed variables of ``band``."""
        return FIX_PENALTY * (1.0 + np.abs(band[self.kl + self.ku, self.pos_w]).max())

    def stacked(self, rhs_w: np.ndarray, rhs_lam: np.ndarray) -> np.ndarray:
        """The right-hand side ``(rhs_w, rhs_lam)`` in KKT order."""
        base = np.empty(self.n)
        base[self.pos_w] = rhs_w
        base[self.pos_lam] = rhs_lam
        return base

    def solve(self, band: np.ndarray, factor: KKTFactor | None, rhs_w: np.ndarray, rhs_lam: np.ndarray,
              fixed: np.ndarray, values: np.ndarray, *, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray, KKTFactor]:
        """Solve :math:`K [d; \\lambda] = [\\text{rhs}_w; \\text{rhs}_\\lambda]` with the variables ``fixed``
        (indices into :math:`w`) at ``values``; ``offset`` (one per KKT position, updated in place) carries
        the target corrections from one solve to the next. Returns :math:`d`, :math:`\\lambda` and the
        factorization used (``factor`` when it could be reused). :class:`numpy.linalg.LinAlgError` when the
        matrix is singular or the fixed values are inconsistent with the dynamics."""
        x, factor = self.solve_at(band, factor, self.stacked(rhs_w, rhs_lam), self.pos_w[fixed],
                                  np.asarray(values, dtype=float), offset=offset, penalty=self.penalty(band))
        return x[self.pos_w], x[self.pos_lam], factor

    def solve_at(self, band: np.ndarray, factor: KKTFactor | None, base: np.ndarray, pos: np.ndarray,
                 values: np.ndarray, *, offset: np.ndarray, penalty: float) -> tuple[np.ndarray, KKTFactor]:
        """:meth:`solve` in KKT order: right-hand side ``base`` (:meth:`stacked`), fixed KKT positions ``pos``,
        the :meth:`penalty` of ``band``; returns the solution in KKT order and the factorization used."""
        target = np.zeros(self.n)
        target[pos] = values
        tol = 1e-10 * (1.0 + np.abs(values).max(initial=0.0))  # the largest target (zero elsewhere)
        if factor is not None and factor.penalty == penalty:
            kept = factor.mask[pos]
            added = pos[~kept]
            # reusable when every factored variable is still fixed (the variables are distinct)
            if np.count_nonzero(kept) == factor.fixed.size and added.size <= self.max_updates:
                x = self._refine(factor, base, target, offset, added, tol)
                if x is not None:
                    return x, factor
        factor = self.factor(band, np.sort(pos), penalty)
        x = self._refine(factor, base, target, offset, pos[:0], tol)
        if x is None:
            raise np.linalg.LinAlgError("fixed values inconsistent with the dynamics (degenerate set)")
        return x, factor

    def _refine(self, factor: KKTFactor, base: np.ndarray, target: np.ndarray, offset: np.ndarray,
                added: np.ndarray, tol: float) -> np.ndarray | None:
        """Penalty solves on ``factor`` (plus the ``added`` positions fixed exactly) with corrected
        targets until every fixed variable hits its value to ``tol``; None if that does not happen."""
        F, pen = factor.fixed, factor.penalty
        values = target[F]
        if added.size:  # Schur complement on the added positions: x = y + Y mu, x[added] = target
            E = np.zeros((self.n, added.size))
            E[added, np.arange(added.size)] = 1.0
            Y = factor.apply(E)
            try:
                S_inv = np.linalg.inv(Y[added, :])
            except np.linalg.LinAlgError:
                return None
            if not np.all(np.isfinite(S_inv)) or np.abs(S_inv).max() * np.abs(Y[added, :]).max() > 1e10:
                return None
        t = values + offset[F]
        for _ in range(self.refinements):
            rhs = base.copy()
            rhs[F] += pen * t
            x = factor.apply(rhs)
            if added.size:
                mu = S_inv @ (target[added] - x[added])
                x = x + Y @ mu
            error = values - x[F]
            if np.abs(error).max(initial=0.0) <= tol:
                offset[F] = t - values
                if added.size:
                    offset[added] = mu / pen
                    x[added] = target[added]
                x[F] = values
                return x
            t = t + error
        return None


def banded_kkt(qp: OCPQP) -> BandedKKT:
    """The :class:`BandedKKT` of ``qp``, built at the first call and kept on it."""
    kkt = getattr(qp, "_banded_kkt", None)
    if kkt is None:
        kkt = qp._banded_kkt = BandedKKT(qp)
    return kkt


def residual_test(kkt: BandedKKT, band: np.ndarray, x: np.ndarray, base: np.ndarray, pos: np.ndarray,
                  scale: float, *, q_fixed: np.ndarray | None = None) -> np.ndarray | None:
    r"""Residual test of a solve ``x`` (KKT order) of the system with right-hand side ``base`` and the KKT
    positions ``pos`` fixed: the dynamics rows and the stationarity rows of the free variables, to
    :math:`10^{-9}` ``scale`` (a numerically singular factorization passes LAPACK's pivot test, not this).

    ``band`` is the unfixed matrix in the layout of :meth:`BandedKKT.matvec_band`. Returns
    :math:`H d + q + C^\top \lambda` at the fixed variables (``q_fixed``: :math:`q` there, when the
    right-hand side holds the saturated rows' prices), or None when the test fails.
    """
    if not np.isfinite(x).all():
        return None
    Mx = kkt.matvec(band, x)
    residual = Mx - base  # H d + C^T lambda + q_it at the variables, C d - b at the dynamics rows
    at_fixed = residual[pos] if q_fixed is None else Mx[pos] + q_fixed
    residual[pos] = 0.0
    tol = 1e-9 * scale
    if np.abs(residual[kkt.pos_lam]).max(initial=0.0) <= tol and (
        np.abs(residual[kkt.pos_w]).max(initial=0.0) <= tol * (1.0 + np.abs(x[kkt.pos_lam]).max(initial=0.0))
    ):
        return at_fixed
    return None


def determined_rows(qp: OCPQP, C: np.ndarray) -> np.ndarray:
    """Bound rows on a component of :math:`x_1` that :math:`u_0` does not reach (a zero row of :math:`B_0`,
    read from the Jacobian values ``C``): :math:`x_0` fixes them, so they are never active. Bool, (n_bounds,)."""
    entries, components = qp.b0_entries
    reached = np.zeros(qp.nx, dtype=bool)
    reached[components[C[entries] != 0.0]] = True
    rows, comps = qp.stage_one_rows
    out = np.zeros(qp.n_bounds, dtype=bool)
    out[rows] = ~reached[comps]
    return out
