"""Why the SQP stopped: :class:`SQPStatus`."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["SQPStatus"]


class SQPStatus(StrEnum):
    """Why :func:`~quadrotor_lib.engine.solver.solve_sqp` stopped.

    A :class:`str` enum: each member equals its lowercase value (``SQPStatus.CONVERGED ==
    "converged"``), so code comparing statuses with strings keeps working.

    ============================  ====================================================
    member                        meaning
    ============================  ====================================================
    ``CONVERGED``                 the scaled KKT tolerances are met
    ``ACCEPTABLE``                the looser "acceptable" tolerances are met for
                                  several consecutive iterations, or where the line
                                  search stalled (see :class:`~quadrotor_lib.engine.solver.SQPOptions`)
    ``MAX_ITERATIONS``            iteration limit reached
    ``TIME_LIMIT``                ``max_time`` reached; the last accepted iterate
    ``LINE_SEARCH_FAILED``        no step along the QP step acceptable to the line search
    ``QP_INFEASIBLE``             the backend reports the QP subproblem infeasible (with
                                  hard state bounds: after the elastic phase found no
                                  point within them, :mod:`~quadrotor_lib.engine.solver.sqp.elastic`)
    ``QP_FAILED``                 the backend failed otherwise (raised a solver error,
                                  did not converge, returned a non-finite step)
    ``NONFINITE``                 the dynamics or the cost returned NaN/inf
    ============================  ====================================================
    """

    CONVERGED = "converged"
    ACCEPTABLE = "acceptable"
    MAX_ITERATIONS = "max_iterations"
    TIME_LIMIT = "time_limit"
    LINE_SEARCH_FAILED = "line_search_failed"
    QP_INFEASIBLE = "qp_infeasible"
    QP_FAILED = "qp_failed"
    NONFINITE = "nonfinite"

    @property
    def success(self) -> bool:
        """True for ``CONVERGED`` and ``ACCEPTABLE``: the iterate is a (near) KKT point."""
        return self in (SQPStatus.CONVERGED, SQPStatus.ACCEPTABLE)

    @property
    def usable(self) -> bool:
        """True when the returned iterate is the result of accepted SQP steps.

        That is every status except the QP failures and ``NONFINITE``: on a QP failure the
        iterate is the one the failed QP was built on (in a one-iteration real-time scheme,
        the unchanged warm start; after the elastic phase, its least violating point), which a
        controller should not apply as a new plan. An infeasible first QP under hard state bounds
        starts the elastic phase, whose steps are usable: a real-time iteration then returns the
        penalized step (``MAX_ITERATIONS``, :attr:`~quadrotor_lib.engine.solver.SQPResult.elastic_penalty` set).
        """
        return self not in (SQPStatus.QP_INFEASIBLE, SQPStatus.QP_FAILED, SQPStatus.NONFINITE)
