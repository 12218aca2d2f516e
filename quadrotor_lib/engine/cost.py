r"""The tracking cost of :class:`~quadrotor_lib.engine.ocp.OptimalControlProblem`: value, gradient, Hessian blocks.

.. math::

    J(x, u) = \sum_{k=0}^{N-1} \big[(x_k - \bar x_k)^\top Q (x_k - \bar x_k)
              + (u_k - \bar u_k)^\top R (u_k - \bar u_k)\big] + (x_N - \bar x_N)^\top Q_N (x_N - \bar x_N),

without a factor 1/2: :math:`\nabla_{x_k} J = 2 Q (x_k - \bar x_k)`, :math:`\nabla_{u_k} J = 2 R (u_k - \bar u_k)`,
:math:`\nabla_{x_N} J = 2 Q_N (x_N - \bar x_N)`, and the Hessian is block diagonal with stage blocks
:math:`\mathrm{blkdiag}(2Q, 2R)` and the terminal block :math:`2 Q_N`. The problem, the QP assembly and
the Hessian code all read the cost from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TrackingCost"]


@dataclass(frozen=True)
class TrackingCost:
    """The quadratic tracking cost (module docstring) of weights ``Q, R, Q_terminal`` and references
    ``x_ref`` (N+1, nx), ``u_ref`` (N, nu)."""

    Q: np.ndarray
    R: np.ndarray
    Q_terminal: np.ndarray
    x_ref: np.ndarray
    u_ref: np.ndarray

    def value(self, X: np.ndarray, U: np.ndarray) -> float:
        """:math:`J(x, u)` at states ``X`` (N+1, nx) and controls ``U`` (N, nu)."""
        dx = X - self.x_ref
        du = U - self.u_ref
        stage = np.vdot(dx[:-1] @ self.Q, dx[:-1]) + np.vdot(du @ self.R, du)
        return float(stage + dx[-1] @ self.Q_terminal @ dx[-1])

    def gradient(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:math:`(\\nabla_x J, \\nabla_u J)`, shapes (N+1, nx) and (N, nu)."""
        gx = 2.0 * (X - self.x_ref) @ self.Q
        gx[-1] = 2.0 * (X[-1] - self.x_ref[-1]) @ self.Q_terminal
        return gx, 2.0 * (U - self.u_ref) @ self.R

    def stage_blocks(self) -> np.ndarray:
        """The stage blocks :math:`\\mathrm{blkdiag}(2Q, 2R)`, shape (N, nx+nu, nx+nu) (a read-only broadcast)."""
        nx, nu = self.Q.shape[0], self.R.shape[0]
        block = np.zeros((nx + nu, nx + nu))
        block[:nx, :nx] = 2.0 * self.Q
        block[nx:, nx:] = 2.0 * self.R
        return np.broadcast_to(block, (self.u_ref.shape[0], nx + nu, nx + nu))

    def terminal_block(self) -> np.ndarray:
        """The terminal block :math:`2 Q_N`."""
        return 2.0 * self.Q_terminal
