r"""The structured QP of an SQP iteration on an :class:`~quadrotor_lib.engine.ocp.OptimalControlProblem`.

Decision vector (stage-interleaved, so every Hessian block is a contiguous block)
:math:`w = [x_0, u_0, x_1, u_1, \dots, x_{N-1}, u_{N-1}, x_N]`. At the iterate
:math:`(w, \lambda)` the QP in the step :math:`d` (and soft-bound slacks :math:`s`) is

.. math::

    \min_{d, s}\; \tfrac12 d^\top H d + \nabla J(w)^\top d + \rho\,\mathbf 1^\top s
    \quad\text{s.t.}\quad
    d_{x_0} = \hat x_0 - x_0,\quad
    d_{x_{k+1}} - A_k d_{x_k} - B_k d_{u_k} = F(x_k, u_k) - x_{k+1},

    \sigma_r\, d_{v_r} \le g_r \;(\text{hard rows}),\qquad
    \sigma_r\, d_{v_r} - s_r \le g_r,\ s_r \ge 0 \;(\text{soft rows}),

with :math:`A_k, B_k` the dynamics Jacobians and one *bound row* :math:`r` per finite
bound: variable :math:`v_r` of :math:`w`, sign :math:`\sigma_r = +1` for an upper bound
and :math:`-1` for a lower one, gap :math:`g_r = \sigma_r(\text{bound}_r - w_{v_r}) \ge 0`.

**Bound-row layout** (the index space of ``working_set`` masks): four groups in this
order -- control upper bounds, control lower bounds, state upper bounds, state lower
bounds (states from :math:`k = 1`; :math:`x_0` is fixed) -- each group stage-major
(stage :math:`k`, then component), finite bounds only. :attr:`OCPQP.bound_stage` and
:attr:`OCPQP.bound_key` give each row's stage and (group, component), which is what
:meth:`OCPQP.shift_working_set` uses to move a mask along the horizon.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.sparse as sp

from ...ocp import OptimalControlProblem
from .kkt_system import KKTSystem

__all__ = ["OCPQP"]


class OCPQP:
    """Sparsity structure and fast assembly of the SQP subproblem of an OCP.

    The structure (sizes, which bounds are finite, hard or soft) is fixed at
    construction; the assembly methods then only fill value arrays, so an MPC can build
    one ``OCPQP`` and reuse it at every control step (see the module docstring for the
    variable and bound-row layouts).

    Parameters
    ----------
    problem : OptimalControlProblem
        Gives the sizes and which bounds are finite; its values may change later.

    Attributes
    ----------
    n_w, n_eq, n_bounds : int
        Number of variables of :math:`w`, equality rows and bound rows.
    bound_var, bound_sign, bound_value, bound_scale, bound_soft : ndarray, shape (n_bounds,)
        Per bound row: variable index in :math:`w`, sign :math:`\\sigma_r`, bound value,
        scale (bound width, or 1 + |bound| for a one-sided bound), soft flag.
    bound_stage : ndarray of int, shape (n_bounds,)
        Stage :math:`k` of the row's variable (controls 0..N-1, states 1..N).
    bound_key : ndarray of int, shape (n_bounds,)
        ``group * max(nx, nu) + component``, the same for one bound at every stage.
    """

    def __init__(self, problem: OptimalControlProblem) -> None:
        N, nx, nu = problem.horizon, problem.nx, problem.nu
        self.N, self.nx, self.nu = N, nx, nu
        ns = nx + nu
        self.n_w = N * ns + nx
        self.n_eq = (N + 1) * nx
        idx = np.arange(self.n_w)
        self.x_idx = np.concatenate([idx[: N * ns].reshape(N, ns)[:, :nx], idx[N * ns :][None]], axis=0)
        self.u_idx = idx[: N * ns].reshape(N, ns)[:, nx:]
        self.soft = problem.state_bound_penalty is not None
        self.checked_callbacks: tuple | None = None  # what solve_sqp last checked the callbacks' shapes for
        self._h_indices, self._h_indptr = _hessian_structure(N, nx, nu)
        self._c_indices, self._c_indptr, self._c_stage_nnz = _constraint_structure(N, nx, nu)
        self._bound_rows(problem)

    def _bound_rows(self, problem: OptimalControlProblem) -> None:
        """One row per finite bound, ``sign * w[var] <= sign * value`` (upper: +1), in the documented layout."""
        var, sign, stage, key, soft = [], [], [], [], []
        n_comp = max(self.nx, self.nu)
        # state bounds at k = 0 are left out: x_0 is fixed to the (checked) initial state
        for group, (idx, first_stage, is_soft) in enumerate(((self.u_idx, 0, False), (self.x_idx[1:], 1, self.soft))):
            lo, hi = _bound_arrays(problem)[group]
            stages = np.broadcast_to(first_stage + np.arange(idx.shape[0])[:, None], idx.shape).ravel()
            comps = np.broadcast_to(np.arange(idx.shape[1]), idx.shape).ravel()
            for side, bound in enumerate((hi, lo)):
                keep = np.isfinite(bound)
                stage.append(stages[keep])
                key.append((2 * group + side) * n_comp + comps[keep])
                var.append(idx.ravel()[keep])
                sign.append(np.full(keep.sum(), 1.0 - 2.0 * side))
                soft.append(np.full(keep.sum(), is_soft))
        self.bound_var = np.concatenate(var).astype(int)
        self.bound_sign = np.concatenate(sign)
        self.bound_soft = np.concatenate(soft).astype(bool)
        self.bound_stage = np.concatenate(stage).astype(int)
        self.bound_key = np.concatenate(key).astype(int)
        self.n_bounds = self.bound_var.size
        self.update_bounds(problem)
        # row of (key, stage), -1 where that bound is infinite: for shift_working_set
        self._row_of = np.full((4 * n_comp, self.N + 1), -1)
        self._row_of[self.bound_key, self.bound_stage] = np.arange(self.n_bounds)

    # ----------------------------------------------------------------- packing
    def update_bounds(self, problem: OptimalControlProblem) -> None:
        """Take new bound *values* from ``problem`` (same finite pattern: see ``OptimalControlProblem.update``)."""
        values, scales = [], []
        for lo, hi in _bound_arrays(problem):
            width = _bound_width(lo, hi)
            for bound in (hi, lo):
                keep = np.isfinite(bound)
                values.append(bound[keep])
                scales.append(width[keep])
        value = np.concatenate(values)
        if value.size != self.n_bounds:
            raise ValueError("the problem's bounds changed which entries are finite; build a new OCPQP")
        self.bound_value, self.bound_scale = value, np.concatenate(scales)

    def pack(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Stack states and controls into the interleaved vector :math:`w`."""
        w = np.empty(self.n_w)
        w[self.x_idx] = X
        w[self.u_idx] = U
        return w

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`pack`."""
        return w[self.x_idx], w[self.u_idx]

    # ----------------------------------------------------------------- working set
    def shift_working_set(self, working_set: np.ndarray, shift: int) -> np.ndarray:
        """Move a bound-row mask ``shift`` stages towards the start of the horizon.

        Row :math:`(k, \\text{bound})` of the result takes the value of row :math:`(k + \\text{shift},
        \\text{bound})` of ``working_set``; stages past the end repeat the last non-terminal stage that has
        that bound, as the MPC warm start repeats its last knot, and the terminal stage :math:`N` keeps its
        own rows (its active bounds come from the terminal cost). ``shift = 0`` returns a copy.

        Parameters
        ----------
        working_set : ndarray of bool, shape (n_bounds,)
            E.g. :attr:`SQPResult.working_set <quadrotor_lib.engine.solver.SQPResult.working_set>`.
        shift : int
            Number of stages, >= 0.

        Returns
        -------
        ndarray of bool, shape (n_bounds,)
        """
        mask = np.asarray(working_set, dtype=bool)
        if mask.shape != (self.n_bounds,):
            raise ValueError(f"working_set must have shape ({self.n_bounds},), got {mask.shape}")
        if isinstance(shift, bool) or not isinstance(shift, int | np.integer) or shift < 0:
            raise ValueError(f"shift must be a non-negative integer, got {shift!r}")
        last = self._last_stage()[self.bound_key]
        terminal = self.bound_stage == self.N
        source_stage = np.where(terminal, self.N, np.minimum(self.bound_stage + shift, np.minimum(last, self.N - 1)))
        source = self._row_of[self.bound_key, source_stage]
        return np.where(source >= 0, mask[np.maximum(source, 0)], False)

    def _last_stage(self) -> np.ndarray:
        """Last stage at which each bound key has a finite bound (-1 where none)."""
        last = np.full(self._row_of.shape[0], -1)
        np.maximum.at(last, self.bound_key, self.bound_stage)
        return last

    # ----------------------------------------------------------------- pieces
    def hessian_values(self, problem: OptimalControlProblem, blocks: np.ndarray,
                       terminal: np.ndarray | None = None) -> np.ndarray:
        """Values of the block-diagonal Hessian in the CSC structure of :meth:`hessian_matrix` (its ``data``),
        from the stage blocks and the terminal block (default :math:`2 Q_N`)."""
        terminal = problem.cost.terminal_block() if terminal is None else terminal
        return np.concatenate([blocks.ravel(), terminal.ravel()])

    def hessian_csc(self, values: np.ndarray) -> sp.csc_matrix:
        """The sparse Hessian (n_w, n_w) with the :meth:`hessian_values` ``values``."""
        # copies: scipy would share the arrays, and a backend may compact a matrix in place (qpsolvers' SIP
        # wrapper calls eliminate_zeros), which would corrupt the next QP's structure or the caller's values
        return sp.csc_matrix((values.copy(), self._h_indices.copy(), self._h_indptr.copy()),
                             shape=(self.n_w, self.n_w))

    def hessian_matrix(self, problem: OptimalControlProblem, blocks: np.ndarray,
                       terminal: np.ndarray | None = None) -> sp.csc_matrix:
        """Sparse block-diagonal Hessian (n_w, n_w) from the stage blocks and the terminal block (:math:`2 Q_N`)."""
        return self.hessian_csc(self.hessian_values(problem, blocks, terminal))

    def constraint_values(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Values of the equality Jacobian in the CSC structure of :meth:`constraint_jacobian` (its ``data``)."""
        N, nx = self.N, self.nx
        stage = np.empty((N, self._c_stage_nnz))
        xcols = np.empty((N, nx, 1 + nx))
        xcols[:, :, 0] = 1.0
        xcols[:, :, 1:] = -np.swapaxes(A, 1, 2)
        stage[:, : nx * (1 + nx)] = xcols.reshape(N, -1)
        stage[:, nx * (1 + nx) :] = -np.swapaxes(B, 1, 2).reshape(N, -1)
        return np.concatenate([stage.ravel(), np.ones(nx)])

    def constraint_csc(self, values: np.ndarray) -> sp.csc_matrix:
        """The sparse equality Jacobian (n_eq, n_w) with the :meth:`constraint_values` ``values``."""
        return sp.csc_matrix((values.copy(), self._c_indices.copy(), self._c_indptr.copy()),  # copies: hessian_csc
                             shape=(self.n_eq, self.n_w))

    def constraint_jacobian(self, A: np.ndarray, B: np.ndarray) -> sp.csc_matrix:
        """Jacobian of the equality constraints with respect to :math:`w`."""
        return self.constraint_csc(self.constraint_values(A, B))

    def constraint_transpose_product(self, A: np.ndarray, B: np.ndarray, lam: np.ndarray) -> np.ndarray:
        r""":math:`C^\top \lambda` from the Jacobians, without the sparse matrix: on :math:`x_k`,
        :math:`\lambda_k - A_k^\top \lambda_{k+1}` (:math:`\lambda_N` on :math:`x_N`), on :math:`u_k`,
        :math:`-B_k^\top \lambda_{k+1}`; ``lam`` has shape (N+1, nx)."""
        gx = lam.copy()
        gx[:-1] -= np.einsum("kij,ki->kj", A, lam[1:])
        return self.pack(gx, -np.einsum("kij,ki->kj", B, lam[1:]))

    def stage_vector(self, values: np.ndarray) -> np.ndarray:
        """A vector over :math:`w` from per-stage values (N, nx+nu); zero on :math:`x_N`."""
        out = np.zeros(self.n_w)
        out[: self.N * (self.nx + self.nu)] = values.ravel()
        return out

    def bound_gaps(self, w: np.ndarray) -> np.ndarray:
        """Gap of every bound row at ``w`` (>= 0 when satisfied), shape (n_bounds,)."""
        return self.bound_sign * (self.bound_value - w[self.bound_var])

    def hard_violation(self, w: np.ndarray) -> np.ndarray:
        """Violation of the hard bounds at ``w``, one entry per hard bound row."""
        return np.maximum(0.0, -self.bound_gaps(w)[~self.bound_soft])

    def bound_multipliers(self, z: np.ndarray) -> np.ndarray:
        """Signed bound multipliers per variable of :math:`w` (upper positive, lower negative)."""
        out = np.zeros(self.n_w)
        np.add.at(out, self.bound_var, self.bound_sign * z)
        return out

    @functools.cached_property
    def kkt(self) -> KKTSystem:
        """The KKT algebra of this structure (:class:`~.kkt_system.KKTSystem`), built at the first use."""
        return KKTSystem(self)

    @functools.cached_property
    def hessian_nnz(self) -> int:
        """Number of stored entries of the Hessian (the size of :meth:`hessian_values`)."""
        return self._h_indices.size

    @functools.cached_property
    def b0_entries(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions of the entries of :math:`-B_0` in the values of the equality Jacobian, and their components
        of :math:`x_1`."""
        entries = np.concatenate([np.arange(self._c_indptr[c], self._c_indptr[c + 1]) for c in self.u_idx[0]])
        rows = self._c_indices[entries]
        keep = (rows >= self.nx) & (rows < 2 * self.nx)
        return entries[keep], rows[keep] - self.nx

    @functools.cached_property
    def stage_one_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """Bound rows on :math:`x_1` and their state components."""
        rows = np.flatnonzero((self.bound_stage == 1) & np.isin(self.bound_var, self.x_idx[1]))
        return rows, self.bound_var[rows] - self.x_idx[1][0]


def _bound_arrays(problem: OptimalControlProblem) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """``((u_lo, u_hi), (x_lo, x_hi))`` flattened stage-major, states from :math:`k = 1`."""
    ul, uh = problem.control_bounds()
    xl, xh = problem.state_bounds()
    return tuple((np.asarray(lo).ravel(), np.asarray(hi).ravel()) for lo, hi in ((ul, uh), (xl[1:], xh[1:])))


def _hessian_structure(N: int, nx: int, nu: int) -> tuple[np.ndarray, np.ndarray]:
    """CSC indices and pointers of the block-diagonal Hessian: N dense blocks of nx+nu, one terminal of nx."""
    ns = nx + nu
    stages = (np.arange(N)[:, None] * ns + np.tile(np.arange(ns), ns)[None, :]).ravel()
    indices = np.concatenate([stages, np.tile(N * ns + np.arange(nx), nx)])
    indptr = np.concatenate([np.arange(N * ns) * ns, N * ns * ns + np.arange(nx + 1) * nx])
    return indices.astype(np.int32), indptr.astype(np.int32)


def _constraint_structure(N: int, nx: int, nu: int) -> tuple[np.ndarray, np.ndarray, int]:
    """CSC indices, pointers and per-stage entry count of the equality Jacobian: the columns of :math:`x_k`
    (:math:`k < N`) hold a 1 at row :math:`k n_x + i` and :math:`-A_k[:, i]`, those of :math:`u_k` hold
    :math:`-B_k[:, j]`, those of :math:`x_N` a single 1."""
    rows_x = np.concatenate([np.arange(nx)[:, None], nx + np.tile(np.arange(nx), (nx, 1))], axis=1)
    rows_u = nx + np.tile(np.arange(nx), (nu, 1))
    per_stage_rows = np.concatenate([rows_x.ravel(), rows_u.ravel()])
    indices = (np.arange(N)[:, None] * nx + per_stage_rows[None, :]).ravel()
    indices = np.concatenate([indices, N * nx + np.arange(nx)])
    col_nnz = np.concatenate([np.full(nx, 1 + nx), np.full(nu, nx)])
    col_nnz = np.concatenate([np.tile(col_nnz, N), np.ones(nx, dtype=int)])
    indptr = np.concatenate([[0], np.cumsum(col_nnz)])
    return indices.astype(np.int32), indptr.astype(np.int32), per_stage_rows.size


def _bound_width(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Scale of each bound row: the width of a two-sided bound, else 1 + |bound|."""
    return np.where(np.isfinite(hi - lo), hi - lo, 1.0 + np.abs(np.where(np.isfinite(lo), lo, hi)))
