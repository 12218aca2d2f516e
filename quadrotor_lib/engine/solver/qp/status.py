"""What became of one QP: :class:`QPStatus`."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["QPStatus"]


class QPStatus(StrEnum):
    """What a :class:`~quadrotor_lib.engine.solver.qp.interface.QPSolver` made of one QP.

    ``SOLVED``: a solution that passed the solver's checks; ``NOT_SETTLED``: an iterative method
    (the active set) stopped before it found the solution; ``REJECTED``: a solution that failed a
    check the QP data asks for (equality residual, curvature); ``INFEASIBLE``: the QP has no feasible
    point; ``FAILED``: any other failure (a backend error, an iteration or time limit, an injected fault).
    """

    SOLVED = "solved"
    NOT_SETTLED = "not_settled"
    REJECTED = "rejected"
    INFEASIBLE = "infeasible"
    FAILED = "failed"
