r"""Primal-dual active-set solve of the OCP QP by banded KKT factorizations.

Most QPs of an SQP run or of an MPC step are close to one whose active bound rows are
known: the working set of the previous iteration or control step. For those, one or a
few linear solves give the exact QP solution, where an interior-point backend needs 10-20
factorizations and its set-up. :func:`active_set_solve` runs the *primal-dual active-set*
method (Hintermüller, Ito & Kunisch 2003, for bound constraints) on the QP of
:mod:`~quadrotor_lib.solver.qp`, starting from a given set:

1. with the active rows fixed at their bound (:math:`\sigma_r d_{v_r} = g_r`) and the
   saturated soft rows priced at :math:`\rho`, solve the equality-constrained KKT system

   .. math::

       \begin{bmatrix} H & C^\top \\ C & 0 \end{bmatrix}
       \begin{bmatrix} d \\ \lambda \end{bmatrix} = \begin{bmatrix} -\nabla J \\ b \end{bmatrix}

   with the fixed variables held at their bounds (:meth:`BandedKKT.solve`); the multiplier
   of an active row is then :math:`z_r = -\sigma_r (H d + \nabla J + C^\top\lambda)_{v_r}`;
2. rows the step violates become active, active rows with :math:`z_r < 0` inactive, soft
   active rows with :math:`z_r > \rho` saturated (slack :math:`s_r > 0`, :math:`z_r = \rho`),
   saturated rows whose slack would be negative active again;
3. stop when nothing changes: then every row is feasible and every multiplier has its
   sign, i.e. :math:`(d, \lambda, z)` satisfies the KKT conditions of the QP with *all*
   bound rows (bound screening is not needed on this path). For a convex QP that is its
   solution; for an indefinite Lagrangian Hessian the caller tests the inertia on the active set.

Safeguards: when the rows an iteration adds conflict with the active ones (a degenerate
set whose bound values the dynamics cannot meet), only the more violated half is added,
and a single conflicting row is left out; when a set comes back (a cycle), one change is
made per iteration; and when no iteration has asked for fewer changes than the best so far for
``STALL_LIMIT`` iterations, the method gives up (the set is not settling). It is not
guaranteed to converge; when the set has not settled after the allowed iterations the caller
sends the QP to the backend (Clarabel) with every bound row. On the looping MPC (N = 50) the
set settles within 21 iterations on every step of the disturbed runs measured, in one
iteration on most steps.

The KKT matrix is ordered stage by stage, :math:`[\lambda_k, x_k, u_k]`, so it is banded
with half-bandwidth :math:`2 n_x + n_u - 1`, and a banded LU (LAPACK ``gbtrf``) costs
:math:`O(N (2 n_x + n_u)^3)`: about 0.15 ms at :math:`N = 50` here. Later iterations reuse
it when they only add fixed variables (a Schur complement on those), and the corrections
of the fixed-variable targets are carried from one solve to the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg.blas import dgbmv
from scipy.linalg.lapack import dgbtrf, dgbtrs

from .qp import OCPQP

__all__ = ["ActiveSetSolution", "BandedKKT", "KKTFactor", "active_set_solve", "banded_kkt", "determined_rows"]

_INACTIVE, _ACTIVE, _SATURATED = 0, 1, 2
_NO_INDEX = np.zeros(0, dtype=np.intp)
_NO_ROWS = np.zeros(0, dtype=bool)  # the saturated mask of a QP without soft rows (never indexed into)
FIX_PENALTY = 1e6  # fixed variables are held by this times 1 + max |H_jj| (also the inertia test's weight)
STALL_LIMIT = 10  # iterations without a new fewest number of changes after which the method gives up


@dataclass
class ActiveSetSolution:
    """Outcome of :func:`active_set_solve`.

    ``d``, ``lam``, ``z``, ``slack`` and ``fixed`` are None unless ``converged``; ``rows`` flags
    the rows of the last iterate that were active, saturated or violated (the next QP's start).
    """

    converged: bool
    iterations: int
    rows: np.ndarray
    d: np.ndarray | None = None
    lam: np.ndarray | None = None
    z: np.ndarray | None = None
    slack: np.ndarray | None = None
    fixed: np.ndarray | None = None  # rows held at their bound (active, not saturated) in the solution

    @property
    def active(self) -> int:
        """Number of rows at their bound (active or saturated) in the solution."""
        return int(self.rows.sum())


class BandedKKT:
    """Banded storage of the KKT matrix of an :class:`~quadrotor_lib.solver.qp.OCPQP`.

    Built once per QP structure; :meth:`assemble` fills the band from the Hessian and the
    equality Jacobian, :meth:`solve` fixes variables and solves.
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
        # structure of the Hessian and Jacobian OCPQP assembles (their .data follow it)
        H = sp.csc_matrix((np.ones(qp._h_indices.size), qp._h_indices, qp._h_indptr), shape=(qp.n_w, qp.n_w))
        C = qp.constraint_jacobian(np.ones((N, nx, nx)), np.ones((N, nx, nu)))
        self._patterns = (H.indices, H.indptr, C.indices, C.indptr)
        rows, cols, _ = self._coo(H, C)
        self.kl = self.ku = int(np.abs(rows - cols).max())  # bandwidths from the actual sparsity
        self.width = 2 * self.kl + self.ku + 1  # LAPACK gbtrf layout: kl extra rows for the LU fill
        self._flat = self._band_index(rows, cols)

    def _coo(self, H: sp.spmatrix, C: sp.spmatrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows, columns (KKT order) and values of the entries of :math:`[H, C^T; C, 0]`."""
        Hc, Cc = H.tocoo(), C.tocoo()
        r = np.concatenate([self.pos_w[Hc.row], self.pos_lam[Cc.row], self.pos_w[Cc.col]])
        c = np.concatenate([self.pos_w[Hc.col], self.pos_w[Cc.col], self.pos_lam[Cc.row]])
        return r, c, np.concatenate([Hc.data, Cc.data, Cc.data])

    def _band_index(self, r: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Flat index of entry (r, c) in the band, ``ab[kl + ku + r - c, c] = a[r, c]``, stored column by
        column (Fortran order, LAPACK's)."""
        return c * self.width + (self.kl + self.ku + r - c)

    def assemble(self, H: sp.csc_matrix | np.ndarray, C: sp.csc_matrix | np.ndarray) -> np.ndarray:
        """Band of :math:`[H, C^T; C, 0]` in the layout of LAPACK ``gbtrf`` (Fortran order).

        ``H`` and ``C`` are CSC matrices, or the 1-D value arrays of the structure
        :class:`~quadrotor_lib.solver.qp.OCPQP` builds (:meth:`~quadrotor_lib.solver.qp.OCPQP.hessian_values`,
        :meth:`~quadrotor_lib.solver.qp.OCPQP.constraint_values`), which skip building the sparse matrices.
        """
        band = np.zeros(self.width * self.n)
        if isinstance(H, np.ndarray) or isinstance(C, np.ndarray):
            if not (isinstance(H, np.ndarray) and isinstance(C, np.ndarray)):
                raise TypeError("H and C must both be sparse matrices or both be value arrays of OCPQP's structure")
            if H.shape != (self._patterns[0].size,) or C.shape != (self._patterns[2].size,):
                raise ValueError(f"value arrays of OCPQP's structure must have shapes ({self._patterns[0].size},) and "
                                 f"({self._patterns[2].size},), got {H.shape} and {C.shape}")
            band[self._flat] = np.concatenate([H, C, C])
            return band.reshape(self.n, self.width).T
        patterns = (H.indices, H.indptr, C.indices, C.indptr)
        if all(np.array_equal(a, b) for a, b in zip(patterns, self._patterns, strict=True)):
            band[self._flat] = np.concatenate([H.data, C.data, C.data])  # the structure OCPQP builds
        else:
            r, c, v = self._coo(H, C)
            np.add.at(band, self._band_index(r, c), v)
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
        """Banded LU (LAPACK ``gbtrf``) of the matrix with ``penalty`` added on the diagonal at
        the KKT positions ``pos`` (sorted) of the fixed variables.

        Raises :class:`numpy.linalg.LinAlgError` when the matrix is singular.
        """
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

    def solve(self, band: np.ndarray, factor: KKTFactor | None, rhs_w: np.ndarray, rhs_lam: np.ndarray,
              fixed: np.ndarray, values: np.ndarray, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray, KKTFactor]:
        """Solve with the variables ``fixed`` (indices into :math:`w`) set to ``values``.

        A factored variable gets a penalty :math:`\\delta (w_j - t_j)^2/2` (:math:`\\delta` =
        :math:`10^6 (1 + \\max_j |H_{jj}|)`), so the matrix keeps its band and stays regular
        when the fixed set is degenerate (more bounds than the dynamics leave free, consistent);
        its target :math:`t_j` is corrected until :math:`w_j = v_j` to 1e-10 (the method of
        multipliers). ``offset`` (one entry per KKT position, updated in place) keeps the last
        correction :math:`t_j - v_j`, so that the next solve of a similar set starts from it and
        usually needs one back-substitution. With the ``factor`` of a set that lacks at most
        ``max_updates`` of the variables (and has no others), the solve reuses it: the added
        variables are fixed exactly by a Schur complement on them; otherwise it factors anew.
        Parameters
        ----------
        band : ndarray
            The unfixed KKT band of :meth:`assemble`.
        factor : KKTFactor or None
            A factorization to reuse, when it fits (above).
        rhs_w, rhs_lam : ndarray
            Right-hand side: :math:`-\\nabla J` (n_w,) and :math:`b` (n_eq,).
        fixed : ndarray of int
            Variables of :math:`w` held fixed, each at most once.
        values : ndarray
            Their values.
        offset : ndarray, shape (n,)
            Target corrections per KKT position, read and updated.

        Returns
        -------
        d, lam : ndarray
            Step (n_w,) and equality multipliers (n_eq,).
        factor : KKTFactor
            The factorization used (the one passed in when it was reused).

        Raises :class:`numpy.linalg.LinAlgError` when the matrix is singular or the fixed values
        are inconsistent with the dynamics.
        """
        x, factor = self.solve_at(band, factor, self.stacked(rhs_w, rhs_lam), self.pos_w[fixed],
                                  np.asarray(values, dtype=float), offset, self.penalty(band))
        return x[self.pos_w], x[self.pos_lam], factor

    def stacked(self, rhs_w: np.ndarray, rhs_lam: np.ndarray) -> np.ndarray:
        """The right-hand side ``(rhs_w, rhs_lam)`` in KKT order."""
        base = np.empty(self.n)
        base[self.pos_w] = rhs_w
        base[self.pos_lam] = rhs_lam
        return base

    def solve_at(self, band: np.ndarray, factor: KKTFactor | None, base: np.ndarray, pos: np.ndarray,
                 values: np.ndarray, offset: np.ndarray, penalty: float) -> tuple[np.ndarray, KKTFactor]:
        """:meth:`solve` with the right-hand side in KKT order (:meth:`stacked`), the fixed variables given by
        their KKT positions ``pos`` (``pos_w[fixed]``) and the :meth:`penalty` of ``band``; returns the solution
        in KKT order (:math:`d` at ``pos_w``, :math:`\\lambda` at ``pos_lam``) and the factorization used."""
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


def banded_kkt(qp: OCPQP) -> BandedKKT:
    """The :class:`BandedKKT` of ``qp``, built at the first call and kept on it."""
    kkt = getattr(qp, "_banded_kkt", None)
    if kkt is None:
        kkt = qp._banded_kkt = BandedKKT(qp)
    return kkt


def _checked(kkt: BandedKKT, band: np.ndarray, x: np.ndarray, base: np.ndarray, pos: np.ndarray, scale: float,
             q_fixed: np.ndarray | None = None) -> np.ndarray | None:
    r"""Residual test of a solve ``x`` (KKT order, :meth:`BandedKKT.solve_at`) of the system with the
    right-hand side ``base`` (:math:`[-q_{it}; b]` in KKT order) and the variables at the KKT positions
    ``pos`` fixed: the dynamics rows and the stationarity rows of the free variables (a numerically
    singular factorization passes LAPACK's pivot test but not this one); ``scale`` is
    :math:`1 + \max |q_{it}| + \max |b|`.

    ``band`` is the unfixed KKT matrix in the layout of BLAS ``gbmv`` (:meth:`BandedKKT.matvec_band`):
    one banded product gives :math:`H d + C^\top \lambda` and :math:`C d`.

    Returns :math:`H d + q + C^\top \lambda` at the fixed variables, from which their bound multipliers
    are read (``q_fixed``, :math:`q` there, when :math:`q_{it}` has the saturated rows' prices), or None when
    the test fails.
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


def _csc(M) -> sp.csc_matrix | np.ndarray:
    """``M`` as a CSC matrix (itself when it is one already); a 1-D array (values of OCPQP's structure) as it is."""
    if isinstance(M, np.ndarray) and M.ndim == 1:
        return M
    return M if sp.issparse(M) and M.format == "csc" else sp.csc_matrix(M)


def determined_rows(qp: OCPQP, C: sp.csc_matrix | np.ndarray) -> np.ndarray:
    """Bound rows on a component of :math:`x_1` that :math:`u_0` does not reach (zero row of :math:`B_0`).

    Parameters
    ----------
    qp : OCPQP
        Layout of the bound rows.
    C : scipy.sparse.csc_matrix or ndarray
        Equality Jacobian of the QP (its :math:`u_0` columns hold :math:`-B_0`), or its values in
        OCPQP's structure (:meth:`~quadrotor_lib.solver.qp.OCPQP.constraint_values`).

    Returns
    -------
    ndarray of bool, shape (n_bounds,)
        Rows :math:`x_0` fixes: never active in the active-set method.
    """
    reached = np.zeros(qp.nx, dtype=bool)
    if isinstance(C, np.ndarray):  # OCPQP's structure: the entries of -B_0 are at known positions
        entries, components = _b0_entries(qp)
        reached[components[C[entries] != 0.0]] = True
    else:
        for col in qp.u_idx[0]:  # columns of u_0 in C hold -B_0 (rows of x_1)
            span = slice(C.indptr[col], C.indptr[col + 1])
            rows = C.indices[span][C.data[span] != 0.0]
            reached[rows[(rows >= qp.nx) & (rows < 2 * qp.nx)] - qp.nx] = True
    rows, comps = _stage_one_rows(qp)
    out = np.zeros(qp.n_bounds, dtype=bool)
    out[rows] = ~reached[comps]
    return out


def _b0_entries(qp: OCPQP) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the entries of :math:`-B_0` in the values of OCPQP's Jacobian, and their components of
    :math:`x_1` (kept on ``qp``)."""
    cached = getattr(qp, "_b0_entries", None)
    if cached is None:
        cols = qp.u_idx[0]
        entries = np.concatenate([np.arange(qp._c_indptr[c], qp._c_indptr[c + 1]) for c in cols])
        rows = qp._c_indices[entries]
        keep = (rows >= qp.nx) & (rows < 2 * qp.nx)
        cached = qp._b0_entries = (entries[keep], rows[keep] - qp.nx)
    return cached


def _stage_one_rows(qp: OCPQP) -> tuple[np.ndarray, np.ndarray]:
    """Bound rows on :math:`x_1` and their state components (kept on ``qp``)."""
    cached = getattr(qp, "_stage_one_rows", None)
    if cached is None:
        rows = np.flatnonzero((qp.bound_stage == 1) & np.isin(qp.bound_var, qp.x_idx[1]))
        cached = qp._stage_one_rows = (rows, qp.bound_var[rows] - qp.x_idx[1][0])
    return cached


def active_set_solve(qp: OCPQP, kkt: BandedKKT, H: sp.spmatrix | np.ndarray, C: sp.spmatrix | np.ndarray, q: np.ndarray,
                     b: np.ndarray, gaps: np.ndarray, rho: float, start: np.ndarray,
                     max_iterations: int) -> ActiveSetSolution:
    """Primal-dual active-set iterations on the QP (module docstring) from the rows ``start``.

    Two safeguards: a row on a state of :math:`x_1` that :math:`u_0` does not reach is never
    active (:math:`x_0` fixes it; a soft one may be saturated), and when the rows an
    iteration adds make the KKT matrix singular (degenerate: more active rows than the
    dynamics leave free), only the more violated half of them is added instead.

    Parameters
    ----------
    qp : OCPQP
        Layout of the bound rows.
    kkt : BandedKKT
        Banded KKT structure of ``qp``.
    H, C : sparse matrix or ndarray
        QP Hessian (n_w, n_w) and equality Jacobian (n_eq, n_w), or both as their 1-D value arrays
        in OCPQP's structure (:meth:`BandedKKT.assemble`).
    q, b : ndarray
        Gradient (n_w,) and equality right-hand side (n_eq,).
    gaps : ndarray, shape (n_bounds,)
        Gaps :math:`g_r` of the rows (:math:`\\sigma_r d_{v_r} \\le g_r`).
    rho : float
        Price of a soft row's slack (0 when there is no soft row).
    start : ndarray of bool, shape (n_bounds,)
        Rows active at the first iterate.
    max_iterations : int
        Linear solves allowed.
    """
    sign, var, soft = qp.bound_sign, qp.bound_var, qp.bound_soft
    H, C = _csc(H), _csc(C)
    determined = determined_rows(qp, C)
    start = start & ~determined
    both = np.bincount(var[start], minlength=qp.n_w) > 1  # both bounds of a variable: keep neither
    state = np.where(start & ~both[var], _ACTIVE, _INACTIVE).astype(np.int8)
    tol_primal = 1e-9 * (1.0 + qp.bound_scale)
    any_soft, hard_determined = bool(soft.any()), determined & ~soft  # a hard determined row never enters
    hard_determined_rows = np.flatnonzero(hard_determined)
    sign_gaps = sign * gaps  # the value sigma_r g_r an active row fixes its variable at
    band = kkt.assemble(H, C)
    product = kkt.matvec_band(band)
    penalty, b_max = kkt.penalty(band), np.abs(b).max(initial=0.0)
    q_scale = 1.0 + np.abs(q).max(initial=0.0) + b_max  # the residual test's scale while no row is saturated
    base = kkt.stacked(-q, b)  # the right-hand side in KKT order while no row is saturated
    row_pos = kkt.pos_w[var]  # KKT position of each row's variable
    factor, last, single = None, None, False
    fewest, stalled = np.inf, 0  # fewest changes an iteration asked for, iterations since
    offset = np.zeros(kkt.n)  # penalty-target corrections, carried from one solve to the next
    seen: set[bytes] = set()
    blocked = np.zeros(qp.n_bounds, dtype=bool)  # rows whose activation made the matrix singular
    for it in range(1, max_iterations + 1):
        active = state == _ACTIVE
        saturated = state == _SATURATED if any_soft else _NO_ROWS
        on = np.flatnonzero(active)
        pos = row_pos[on]
        base_it, scale, q_fixed = base, q_scale, None
        if any_soft and saturated.any():
            q_it = q.copy()
            np.add.at(q_it, var[saturated], sign[saturated] * rho)
            scale = 1.0 + np.abs(q_it).max(initial=0.0) + b_max
            base_it, q_fixed = kkt.stacked(-q_it, b), q[var[on]]
        values = sign_gaps[on]
        try:
            x, new_factor = kkt.solve_at(band, factor, base_it, pos, values, offset, penalty)
            residual = _checked(kkt, product, x, base_it, pos, scale, q_fixed)
            if residual is None:
                if new_factor is not factor:  # a fresh factorization that is numerically singular
                    raise np.linalg.LinAlgError("KKT solve inaccurate")
                x, new_factor = kkt.solve_at(band, None, base_it, pos, values, offset, penalty)
                residual = _checked(kkt, product, x, base_it, pos, scale, q_fixed)
                if residual is None:
                    raise np.linalg.LinAlgError("KKT solve inaccurate")
            factor = new_factor
        except np.linalg.LinAlgError:
            if last is None:  # the start set itself conflicts: start again from no active row
                if not np.any(state != _INACTIVE):
                    return ActiveSetSolution(False, it, state != _INACTIVE)
                state = np.zeros_like(state)
                continue
            # degenerate: the rows just added conflict with the active ones; add the more violated
            # half of them (a single row that conflicts is left out)
            entered = np.flatnonzero((state == _ACTIVE) & (last.state != _ACTIVE))
            if entered.size <= 1:
                blocked[entered] = True
            state = _next_state(last, single, blocked, limit=max(1, entered.size // 2))
            if state is None or state.tobytes() in seen:
                return ActiveSetSolution(False, it, last.state != _INACTIVE)
            continue
        z = np.zeros(qp.n_bounds)
        z_active = -sign[on] * residual
        z[on] = z_active
        excess = sign * x[row_pos] - gaps  # > 0: the row is violated
        violated = excess > tol_primal
        if any_soft:
            z[saturated] = rho
            tol_dual = 1e-9 * (1.0 + np.abs(z).max(initial=0.0))
            saturate = np.flatnonzero(active & soft & (z > rho + tol_dual))
            # a determined row is inactive, or saturated (soft); a violated hard one goes to the backend
            relax = np.flatnonzero((saturated & (excess < -tol_primal)) | (determined & saturated & ~violated))
            inactive = state == _INACTIVE
        else:
            tol_dual = 1e-9 * (1.0 + np.abs(z_active).max(initial=0.0))
            saturate = relax = _NO_INDEX
            inactive = ~active
        if hard_determined_rows.size and violated[hard_determined_rows].any():  # a hard bound x_0 already violates:
            return ActiveSetSolution(False, it, (state != _INACTIVE) | violated)  # the backend's case
        leave = on[z_active < -tol_dual]
        enter = np.flatnonzero(violated & inactive)
        if enter.size > 1:
            enter = enter[np.argsort(-excess[enter] / (1.0 + qp.bound_scale[enter]))]  # most violated first
        if not (leave.size or saturate.size or relax.size or enter.size):
            z = np.where(soft, np.clip(z, 0.0, rho), np.maximum(z, 0.0))
            slack = np.where(saturated, np.maximum(excess, 0.0), 0.0)[soft] if any_soft else np.zeros(0)
            lam = x[kkt.pos_lam].reshape(qp.N + 1, qp.nx)
            return ActiveSetSolution(True, it, state != _INACTIVE, x[kkt.pos_w], lam, z, slack, active)
        last = _Proposal(state, leave[np.argsort(z[leave])] if leave.size > 1 else leave, saturate, relax, enter,
                         determined)
        seen.add(state.tobytes())
        changes = leave.size + saturate.size + relax.size + enter.size
        if changes < fewest:
            fewest, stalled = changes, 0
        else:
            stalled += 1
            if stalled >= STALL_LIMIT:  # no new fewest changes for a while: the set is not settling
                return ActiveSetSolution(False, it, (state != _INACTIVE) | violated)
        nxt = _next_state(last, single, blocked)
        if nxt is not None and nxt.tobytes() in seen:  # a cycle: one change per iteration from here
            single = True
            nxt = _next_state(last, single, blocked)
        if nxt is None or nxt.tobytes() in seen:
            return ActiveSetSolution(False, it, (state != _INACTIVE) | violated)
        state = nxt
    return ActiveSetSolution(False, max_iterations, state != _INACTIVE)


@dataclass
class _Proposal:
    """The changes the solution of the set ``state`` asks for (each array: row indices)."""

    state: np.ndarray
    leave: np.ndarray  # active with z < 0, most negative first
    saturate: np.ndarray  # soft, active with z > rho
    relax: np.ndarray  # saturated with a negative slack
    enter: np.ndarray  # violated, most violated first
    determined: np.ndarray


def _next_state(p: _Proposal, single: bool, blocked: np.ndarray, limit: int | None = None) -> np.ndarray | None:
    """All proposed changes (primal-dual active-set step; at most ``limit`` rows entering, the
    most violated first), or one, after a cycle: the most violated row enters, else the most
    negative multiplier leaves."""
    new = p.state.copy()
    enter = p.enter[~blocked[p.enter]][:limit]
    # every proposed change is a real one (the four lists are disjoint and each changes its rows' state)
    if not single:
        if not (p.leave.size or p.saturate.size or p.relax.size or enter.size):
            return None
        new[p.leave] = _INACTIVE
        if p.saturate.size:
            new[p.saturate] = _SATURATED
        if p.relax.size:
            new[p.relax] = np.where(p.determined[p.relax], _INACTIVE, _ACTIVE)
        if enter.size:
            new[enter] = np.where(p.determined[enter], _SATURATED, _ACTIVE)
    elif enter.size:
        new[enter[0]] = _SATURATED if p.determined[enter[0]] else _ACTIVE
    elif p.leave.size:
        new[p.leave[0]] = _INACTIVE
    elif p.saturate.size:
        new[p.saturate[0]] = _SATURATED
    elif p.relax.size:
        new[p.relax[0]] = _INACTIVE if p.determined[p.relax[0]] else _ACTIVE
    else:
        return None
    return new
