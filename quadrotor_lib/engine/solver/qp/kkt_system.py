r"""The KKT algebra of the OCP QP: the stage blocks, their Riccati factorization, the layout of its vectors.

The KKT matrix

.. math::

    K = \begin{bmatrix} H & C^\top \\ C & 0 \end{bmatrix}

of :mod:`~quadrotor_lib.engine.solver.qp.ocp_qp` is kept as its stage blocks :math:`H_k`, :math:`H_N` and the
dynamics Jacobians :math:`A_k, B_k` (:class:`KKTMatrix`), and factored by the Riccati recursion of
:mod:`~quadrotor_lib.engine.solver.qp.riccati` in :math:`O(N (n_x + n_u)^3)`. Vectors are in KKT order, stage by
stage :math:`[\lambda_k, x_k, u_k]`. Variables held at a value (the active bound rows of
:mod:`~quadrotor_lib.engine.solver.qp.active_set`) get a penalty :math:`\delta (w_j - t_j)^2/2`,
:math:`\delta = 10^6 (1 + \max_j |H_{jj}|)`, whose targets :math:`t_j` are corrected until :math:`w_j`
meets its value (the method of multipliers, :func:`~quadrotor_lib.engine.solver.qp.active_set_steps.fixed_solve`):
the structure is kept, and a degenerate but consistent fixed set stays regular.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import riccati

__all__ = ["FIX_PENALTY", "REFINEMENTS", "KKTFactor", "KKTMatrix", "KKTSystem", "determined_rows",
           "kkt_positions"]

FIX_PENALTY = 1e6  # fixed variables are held by this times 1 + max |H_jj| (also the inertia test's weight)
REFINEMENTS = 6  # corrections of the penalty targets before a fixed set counts as inconsistent


def kkt_positions(w_index: np.ndarray, nx: int, nu: int) -> np.ndarray:
    """KKT positions of the entries ``w_index`` of :math:`w = [x_0, u_0, \\dots, x_N]`: entry :math:`j` of
    stage :math:`k` (over :math:`[x_k, u_k]`) sits at :math:`k (2 n_x + n_u) + n_x + j`."""
    w_index = np.asarray(w_index, dtype=np.intp)
    return (w_index // (nx + nu)) * (2 * nx + nu) + nx + w_index % (nx + nu)


@dataclass
class KKTFactor:
    """Riccati factorization of a KKT matrix (with the penalties of its fixed variables)."""

    parts: tuple  # (P, S, L, D) of riccati.factor
    negative: int  # negative eigenvalues of the reduced Hessian (riccati.factor's inertia count; -1: singular)


class KKTMatrix(NamedTuple):
    """The KKT matrix as its stage blocks (N, nx+nu, nx+nu), terminal block and dynamics Jacobians (a named tuple,
    which the numba kernels take as it is)."""

    blocks: np.ndarray
    terminal: np.ndarray
    A: np.ndarray
    B: np.ndarray

    def penalty(self) -> float:
        """Weight :math:`\\delta = 10^6 (1 + \\max_j |H_{jj}|)` that holds the fixed variables."""
        return FIX_PENALTY * (1.0 + max(np.abs(np.diagonal(self.blocks, axis1=1, axis2=2)).max(initial=0.0),
                                        np.abs(np.diagonal(self.terminal)).max(initial=0.0)))

    def with_penalty(self, pos: np.ndarray, penalty: float) -> KKTMatrix:
        """The matrix with ``penalty`` added on the diagonal at the KKT positions ``pos`` (itself when none)."""
        if not pos.size:
            return self
        nx, nu = self.B.shape[1], self.B.shape[2]
        blocks, terminal = riccati.add_diagonal(self.blocks, self.terminal, pos, np.full(pos.size, penalty), nx, nu)
        return KKTMatrix(blocks, terminal, self.A, self.B)

    def factor(self, pos: np.ndarray, penalty: float) -> KKTFactor:
        """Riccati factorization with ``penalty`` added on the diagonal at the KKT positions ``pos``."""
        m = self.with_penalty(pos, penalty)
        parts, negative = riccati.factor(m.blocks, m.terminal, m.A, m.B)
        return KKTFactor(parts, int(negative))


class KKTSystem:
    """The KKT layout of an :class:`~quadrotor_lib.engine.solver.qp.ocp_qp.OCPQP` (module docstring).

    Built once per QP structure; :meth:`assemble` reads the stage blocks from the value arrays of the Hessian
    and of the equality Jacobian, :meth:`stacked` puts a right-hand side in KKT order.
    """

    def __init__(self, qp) -> None:  # an OCPQP, which builds it (OCPQP.kkt): this module does not import it
        N, nx, nu = qp.N, qp.nx, qp.nu
        block = 2 * nx + nu
        self.N, self.nx, self.nu = N, nx, nu
        self.pos_w = kkt_positions(np.arange(qp.n_w), nx, nu)
        self.pos_lam = ((np.arange(N + 1) * block)[:, None] + np.arange(nx)).ravel()
        self.n = N * block + 2 * nx
        self.n_w = qp.n_w
        self._sizes = (qp.hessian_nnz, qp.constraint_values(np.zeros((N, nx, nx)), np.zeros((N, nx, nu))).size)

    def assemble(self, H: np.ndarray, C: np.ndarray) -> KKTMatrix:
        """The :class:`KKTMatrix` of the value arrays of :meth:`~.ocp_qp.OCPQP.hessian_values`
        and :meth:`~.ocp_qp.OCPQP.constraint_values`."""
        if np.shape(H) != (self._sizes[0],) or np.shape(C) != (self._sizes[1],):
            raise ValueError(f"H and C must be value arrays of OCPQP's structure, shapes ({self._sizes[0]},) and "
                             f"({self._sizes[1]},), got {np.shape(H)} and {np.shape(C)}")
        N, nx, nu = self.N, self.nx, self.nu
        ns = nx + nu
        blocks = np.swapaxes(H[: N * ns * ns].reshape(N, ns, ns), 1, 2)  # CSC: column by column
        terminal = H[N * ns * ns :].reshape(nx, nx).T
        stage = C[: -nx].reshape(N, -1)  # per stage: nx columns [1, -A[:, i]], then nu columns -B[:, j]
        A = -np.swapaxes(stage[:, : nx * (1 + nx)].reshape(N, nx, 1 + nx)[:, :, 1:], 1, 2)
        B = -np.swapaxes(stage[:, nx * (1 + nx) :].reshape(N, nu, nx), 1, 2)
        return KKTMatrix(np.ascontiguousarray(blocks), np.ascontiguousarray(terminal), np.ascontiguousarray(A),
                         np.ascontiguousarray(B))

    def stacked(self, rhs_w: np.ndarray, rhs_lam: np.ndarray) -> np.ndarray:
        """The right-hand side ``(rhs_w, rhs_lam)`` in KKT order."""
        base = np.empty(self.n)
        base[self.pos_w] = rhs_w
        base[self.pos_lam] = rhs_lam
        return base


def determined_rows(qp, C: np.ndarray) -> np.ndarray:
    """Bound rows on a component of :math:`x_1` that :math:`u_0` does not reach (a zero row of :math:`B_0`,
    read from the Jacobian values ``C``): :math:`x_0` fixes them, so they are never active. Bool, (n_bounds,)."""
    entries, components = qp.b0_entries
    reached = np.zeros(qp.nx, dtype=bool)
    reached[components[C[entries] != 0.0]] = True
    rows, comps = qp.stage_one_rows
    out = np.zeros(qp.n_bounds, dtype=bool)
    out[rows] = ~reached[comps]
    return out
