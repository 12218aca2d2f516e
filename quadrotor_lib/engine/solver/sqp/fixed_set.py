r"""The fixed-set convexification: a Lagrangian candidate for a QP method that needs a convex QP.

A method that finds KKT points of indefinite QPs (the active set) tests the inertia on the rows it holds
active; a method that needs a convex QP (Clarabel alone, ``SQPOptions(qp_solver="clarabel")``) cannot.
For it, the hard rows of the working set that the iterate sits at are held at their bound
:math:`t_{v_r} = \sigma_r g_r` by the penalty :math:`\tfrac\gamma2 (d_v - t_v)^2`,
:math:`\gamma = 10^3 (1 + \max_j |H_{jj}|)`: on the QP's solutions that keep the rows active the penalty
and its gradient vanish, so the Riccati convexification of the penalized Hessian
(:func:`~quadrotor_lib.engine.solver.qp.convexification`) changes the QP only off that active set. The step is
accepted when the held rows' multipliers in the plain QP, :math:`z_r + \gamma(\sigma_r d_{v_r} - g_r)`,
are non-negative (a KKT point of the plain QP). It is never tried with the default QP method (what it buys
with Clarabel alone: ``benchmarks/results/sqp_benchmark.md``, "Clarabel alone").
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..qp import OCPQP, Convexified, QPSolution, convexify, determined_rows

__all__ = ["FixedSet"]

_PENALTY = 1e3  # gamma, times 1 + max |H_jj|
_TOL = 1e-6  # a held row's multiplier below -this times 1 + max |z| means the row would leave
_AT_BOUND = 1e-8  # a row of the working set whose gap is below this times 1 + its scale is held


@dataclass(frozen=True)
class FixedSet:
    """Bound ``rows`` held at their bound (module docstring): their variables ``var`` (indices in :math:`w`),
    signs, gaps and the ``penalty`` :math:`\\gamma`."""

    rows: np.ndarray
    var: np.ndarray
    sign: np.ndarray
    gaps: np.ndarray
    penalty: float

    @classmethod
    def at_bound(cls, qp: OCPQP, gaps: np.ndarray, C: np.ndarray, working_set: np.ndarray,
                 blocks: np.ndarray, terminal: np.ndarray) -> FixedSet | None:
        """The hard rows of ``working_set`` whose gap is below ``_AT_BOUND`` of their scale (not a row
        :math:`x_0` determines), the penalty scaled to the ``blocks``; None when there is none or a variable
        is held twice."""
        at = gaps <= _AT_BOUND * (1.0 + qp.bound_scale)
        rows = np.flatnonzero(working_set & at & ~qp.bound_soft & ~determined_rows(qp, C))
        if not rows.size or np.unique(qp.bound_var[rows]).size < rows.size:
            return None
        scale = max(np.abs(np.diagonal(blocks, axis1=1, axis2=2)).max(), np.abs(np.diagonal(terminal)).max())
        return cls(rows, qp.bound_var[rows], qp.bound_sign[rows], gaps[rows], _PENALTY * (1.0 + scale))

    def convexify(self, qp: OCPQP, blocks: np.ndarray, terminal: np.ndarray, A: np.ndarray, B: np.ndarray,
                  b_dyn: np.ndarray) -> tuple[Convexified, np.ndarray] | None:
        r"""The convexification of :math:`H + \gamma \sum_r e_{v_r} e_{v_r}^\top` and the QP's gradient
        correction over :math:`w` (the convexification's and the penalty's :math:`-\gamma t_v`); None when the
        reduced Hessian stays indefinite."""
        blocks, terminal = blocks.copy(), terminal.copy()
        ns, N = blocks.shape[1], blocks.shape[0]
        stage, comp = np.minimum(self.var // ns, N), self.var - np.minimum(self.var // ns, N) * ns
        on_stage = stage < N
        blocks[stage[on_stage], comp[on_stage], comp[on_stage]] += self.penalty
        terminal[comp[~on_stage], comp[~on_stage]] += self.penalty
        convex = convexify(blocks, terminal, A, B, b_dyn)
        if convex is None:
            return None
        q_shift = qp.stage_vector(convex.gradient_shift)
        q_shift[self.var] += -self.penalty * self.sign * self.gaps
        return convex, q_shift

    def held(self, solution: QPSolution) -> QPSolution:
        """A solved QP's ``solution`` with the held rows' multipliers of the plain QP and the rows active; rejected
        when one of them is negative (the row would leave the set)."""
        z = solution.z
        held = z[self.rows] + self.penalty * (self.sign * solution.step[self.var] - self.gaps)
        if held.size and held.min() < -_TOL * (1.0 + np.abs(z).max()):
            return solution.rejected(f"{solution.reason} (rejected: a held row leaves)")
        z, active = z.copy(), solution.active.copy()
        z[self.rows], active[self.rows] = np.maximum(held, 0.0), True
        return replace(solution, z=z, active=active)
