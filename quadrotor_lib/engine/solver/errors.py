"""Exceptions of the SQP solver.

Solver *failures* (a QP the backend cannot solve, a line search that stalls, a time
budget that runs out) are not exceptions: :func:`~quadrotor_lib.engine.solver.solve_sqp`
reports them in :attr:`SQPResult.status <quadrotor_lib.engine.solver.SQPResult.status>`.
Exceptions are for mistakes of the caller, found before or while the solver starts:

- :class:`InvalidOptionError` -- a bad :class:`~quadrotor_lib.engine.solver.SQPOptions` value,
  e.g. a misspelt ``qp_options`` key (raised at construction);
- :class:`InvalidInputError` -- a bad guess or a user callback returning arrays of the
  wrong shape.

Both derive from :class:`ValueError` (so ``except ValueError`` keeps working) and from
:class:`SQPError`, the base class of this package's exceptions. Errors raised *inside*
a user callback (dynamics, Jacobians, Hessian) are never caught: they propagate as is.
"""

from __future__ import annotations

__all__ = ["SQPError", "InvalidOptionError", "InvalidInputError"]


class SQPError(Exception):
    """Base class of the exceptions raised by the SQP solver."""


class InvalidOptionError(SQPError, ValueError):
    """An :class:`~quadrotor_lib.engine.solver.SQPOptions` field (or one of its ``qp_options``) is invalid."""


class InvalidInputError(SQPError, ValueError):
    """A guess passed to the solver, or an array returned by a user callback, is invalid."""
