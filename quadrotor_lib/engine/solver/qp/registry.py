r"""The QP methods by name: :func:`make_qp_solver` and the registry :data:`QP_METHODS` behind it.

Every method is a :class:`~.interface.QPSolver` (``solve(QPData) -> QPSolution``); its settings
belong to it, given here as keywords:

==================  ==========================================================================
``"default"``       the SQP's cascade (:mod:`.cascade`): the active-set method (at most
                    ``active_set_iterations`` KKT solves), then the interior-point method (at most
                    ``interior_point_iterations``; 0 leaves it out), then the qpsolvers ``backend``
                    with ``backend_options`` and ``adaptive_tolerance``; ``polish``: the active set
                    polishes a fallback's solution
``"active-set"``    the primal-dual active-set method alone (:mod:`.active_set`); ``max_iterations``
``"interior-point"``  Mehrotra's method alone (:mod:`.interior_point`); ``max_iterations``, ``tol``,
                    ``acceptable_tol``
any qpsolvers name  that backend alone (``"clarabel"``, ``"piqp"``, ``"osqp"``, ``"proxqp"``, ...:
                    :class:`~.qpsolvers_backend.QpsolversSolver`); its own settings as keywords
==================  ==========================================================================

A new method is one module with a :class:`~.interface.QPSolver` subclass and one line in
:data:`QP_METHODS`; a method of the user's own goes straight into ``SQPOptions(qp_solver=...)``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import qpsolvers

from ..errors import InvalidOptionError
from . import active_set, interior_point
from .active_set import ActiveSetSolver
from .cascade import QPCascade
from .interface import QPSolver
from .interior_point import InteriorPointSolver
from .qpsolvers_backend import QpsolversSolver

__all__ = ["QP_METHODS", "make_qp_solver", "qp_method_names"]


def _default(*, active_set_iterations: int = active_set.DEFAULT_ITERATIONS,
             interior_point_iterations: int = interior_point.DEFAULT_ITERATIONS, backend: str = "clarabel",
             backend_options: dict[str, Any] | None = None, adaptive_tolerance: bool = True,
             polish: bool = True) -> QPSolver:
    last = QpsolversSolver(backend, backend_options, adaptive_tolerance=adaptive_tolerance)
    if interior_point_iterations:
        last = QPCascade(InteriorPointSolver(interior_point_iterations), last)
    return QPCascade(ActiveSetSolver(active_set_iterations), last, polish=polish)


#: The structured methods of this package, by name (the qpsolvers backends are added by name at each call).
QP_METHODS: dict[str, Callable[..., QPSolver]] = {
    "default": _default,
    "active-set": ActiveSetSolver,
    "interior-point": InteriorPointSolver,
}


def qp_method_names() -> list[str]:
    """Every name :func:`make_qp_solver` takes here: the registry's and the installed qpsolvers backends'."""
    return list(QP_METHODS) + sorted(qpsolvers.available_solvers)


def make_qp_solver(name: str, **settings: Any) -> QPSolver:
    """A fresh QP method by ``name`` (module docstring), with its ``settings``.

    Raises
    ------
    InvalidOptionError
        ``name`` is neither in :data:`QP_METHODS` nor an installed qpsolvers backend, or a setting
        is not one the method takes.
    """
    if not isinstance(name, str):
        raise InvalidOptionError(f"name must be a QP method's name (a str), got {type(name).__name__}")
    if name in QP_METHODS:
        try:
            return QP_METHODS[name](**settings)
        except (TypeError, ValueError) as exc:  # an unknown setting, or a value the method refuses
            raise InvalidOptionError(f"QP method {name!r}: {exc}") from exc
    if name in qpsolvers.available_solvers:
        return QpsolversSolver(name, settings)
    raise InvalidOptionError(f"no QP method {name!r}; available: {qp_method_names()}")
