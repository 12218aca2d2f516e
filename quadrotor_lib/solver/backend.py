r"""The qpsolvers glue: option checks, backend defaults and the guarded backend call.

Every QP goes through :func:`qpsolvers.solve_problem` (looked up on the module at each
call, so tests can monkeypatch it), which returns primal and dual solutions and the
backend's status. :func:`solve_qp` turns a *failed solve* into a status string and
lets everything else propagate:

- caught: :class:`qpsolvers.SolverError` and :class:`qpsolvers.ProblemError` (e.g.
  Clarabel's ``"Solver failed to build problem"`` when its factorization panics), and
  the exceptions a backend documents for a failed solve (:data:`BACKEND_FAILURES`: OSQP
  raises ``osqp.OSQPException`` at set-up when the KKT matrix of a non-convex QP does not
  factorize; quadprog and CVXOPT raise :class:`ValueError` / :class:`ArithmeticError`
  on a non-convex or rank-deficient QP);
- not caught: :class:`qpsolvers.ParamError` and anything else (a bad option, a
  programming error) -- those are bugs to see, not QP failures to fall back from.

Warnings emitted by the backend during a solve are recorded and returned (they end up
in :attr:`SQPIteration.qp_warnings <quadrotor_lib.solver.SQPIteration.qp_warnings>`),
not silenced.
"""

from __future__ import annotations

import importlib
import inspect
import math
import re
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import qpsolvers

from .errors import InvalidOptionError

__all__ = [
    "BACKEND_DEFAULT_OPTIONS",
    "BACKEND_FAILURES",
    "QPOutcome",
    "check_qp_options",
    "clarabel_tolerances",
    "solve_qp",
]

# First-order backends stop at 1e-3..1e-5 by default, far too loose for the SQP's
# equality-residual check; these defaults make them usable by name (override in qp_options).
# Clarabel: presolve off -- it only removes rows with infinite bounds, and OCPQP never
# builds one; it saved about 0.6 ms of the 3.1 ms median real-time MPC step (N=50, same
# run, same tracking). The SQP also adapts the gap/feasibility tolerances to the KKT
# residual (clarabel_tolerances). Measured and not kept: iterative refinement off (10-25 %
# faster QPs but controls 4e-5 off on a one-iteration convex OCP), max_step_fraction 0.995
# (a cart-pole QP hit max_iter), equilibration off (same median, 14 ms outliers), the faer
# solver (no faster). About half of a small QP's time is Clarabel's set-up (equilibration,
# symbolic factorization), redone at every call.
BACKEND_DEFAULT_OPTIONS: dict[str, dict] = {
    "clarabel": {"presolve_enable": False},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9},
    "proxqp": {"eps_abs": 1e-9},
}

# Exceptions a backend raises for a failed solve, by backend: (module, attribute) pairs
# resolved lazily, or builtin exception classes.
BACKEND_FAILURES: dict[str, tuple[type[BaseException] | tuple[str, str], ...]] = {
    "osqp": (("osqp", "OSQPException"),),
    "quadprog": (ValueError,),
    "cvxopt": (ValueError, ArithmeticError),
}

# Keywords qpsolvers.solve_problem itself accepts for every backend.
_GENERIC_KEYS = frozenset({"initvals", "verbose"})


@dataclass
class QPOutcome:
    """One backend call: the solution (None when the solve failed), its status and warnings."""

    solution: qpsolvers.Solution | None
    status: str
    warnings: list[str] = field(default_factory=list)


def _failure_types(solver: str) -> tuple[type[BaseException], ...]:
    types: list[type[BaseException]] = [qpsolvers.SolverError, qpsolvers.ProblemError]
    for entry in BACKEND_FAILURES.get(solver, ()):
        if isinstance(entry, tuple):
            try:
                types.append(getattr(importlib.import_module(entry[0]), entry[1]))
            except (ImportError, AttributeError):  # backend without that exception class
                continue
        else:
            types.append(entry)
    return tuple(types)


def _status_of(solution: qpsolvers.Solution) -> str:
    extras = solution.extras or {}
    status = extras.get("status")
    if status is None:
        status = getattr(extras.get("info"), "status", None)
    return str(status) if status is not None else ("found" if solution.found else "failed")


def solve_qp(solver: str, problem: qpsolvers.Problem, options: Mapping[str, Any]) -> QPOutcome:
    """Solve one QP with the backend ``solver``; a failed solve is a status, not an exception.

    Parameters
    ----------
    solver : str
        qpsolvers backend name.
    problem : qpsolvers.Problem
        The QP :math:`\\min \\tfrac12 x^\\top P x + q^\\top x` s.t. :math:`Gx \\le h,\\ Ax = b`.
    options : mapping
        Keyword arguments for the backend.

    Returns
    -------
    QPOutcome
        ``solution`` is None unless the backend reports success (Clarabel's
        ``AlmostSolved`` counts: the SQP checks the step itself) and ``x`` is finite.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            solution = qpsolvers.solve_problem(problem, solver=solver, **options)
        except _failure_types(solver) as exn:
            return QPOutcome(None, f"{type(exn).__name__}: {exn}", [str(w.message) for w in caught])
    messages = [str(w.message) for w in caught]
    status = _status_of(solution)
    found = solution.found or status == "AlmostSolved"
    if not found or solution.x is None or not np.all(np.isfinite(solution.x)):
        return QPOutcome(None, status, messages)
    return QPOutcome(solution, status, messages)


def clarabel_tolerances(kkt: float) -> dict[str, float]:
    """Clarabel tolerances adapted to the SQP's KKT residual: :math:`\\mathrm{clip}(10^{-2}\\,\\mathrm{kkt},
    10^{-10}, 10^{-8})` on the gap and feasibility (tight near the solution).

    Looser upper limits (gap 1e-5, feasibility 1e-7) saved 2 of 17 interior-point iterations
    on the looping but cost a second SQP iteration on the convex double integrator and
    accuracy with other backends' reference runs, so they are not used.
    """
    tol = float(np.clip(1e-2 * kkt, 1e-10, 1e-8))
    return {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol, "tol_ktratio": 1e-6}


# ----------------------------------------------------------------------------- option checks


def _check_by_setattr(solver: str, settings: object, options: Mapping[str, Any], skip: frozenset) -> None:
    """Assign each option to a fresh settings object: unknown names and wrong types raise there."""
    for key, value in options.items():
        if key in skip:
            continue
        try:
            setattr(settings, key, value)
        except AttributeError as exn:
            raise InvalidOptionError(f"qp_options key {key!r} is not a {solver} setting") from exn
        except (TypeError, ValueError, OverflowError) as exn:
            raise InvalidOptionError(
                f"qp_options[{key!r}] = {value!r} has the wrong type for {solver}: {str(exn).splitlines()[0]}"
            ) from exn


def _check_clarabel(options: Mapping[str, Any]) -> None:
    import clarabel

    _check_by_setattr("clarabel", clarabel.DefaultSettings(), options, _GENERIC_KEYS)


def _check_piqp(options: Mapping[str, Any]) -> None:
    import piqp

    _check_by_setattr("piqp", piqp.SparseSolver().settings, options, _GENERIC_KEYS | {"backend"})


def _check_osqp(options: Mapping[str, Any]) -> None:
    import osqp

    ext = osqp.OSQP().ext
    # names handled by osqp.OSQP.update_settings / qpsolvers besides the settings struct
    extra = _GENERIC_KEYS | {"rho", "solver_type", "cg_preconditioner", "polish", "warm_start", "raise_error"}
    _check_by_setattr("osqp", ext.OSQPSettings(), options, extra)


_PROXQP_ARG = re.compile(r"(\w+): ([\w. |\[\]=,*()]+?)(?: = [^,]+)?(?:, |\) ->)")


def _check_proxqp(options: Mapping[str, Any]) -> None:
    from proxsuite import proxqp

    # nanobind functions have no inspect.signature: read the one in the docstring
    params = dict(_PROXQP_ARG.findall(proxqp.sparse.solve.__doc__.split("\n", 1)[0]))
    for data in ("H", "g", "A", "b", "C", "l", "u"):  # the QP data, set by qpsolvers
        params.pop(data, None)
    for key, value in options.items():
        if key in _GENERIC_KEYS | {"backend"}:
            continue
        if key not in params:
            raise InvalidOptionError(f"qp_options key {key!r} is not a proxqp setting; known: {sorted(params)}")
        kind = params[key].split(" |")[0]
        numeric = {"float": (int, float), "int": (int,), "bool": (bool,)}.get(kind)
        if numeric and (not isinstance(value, numeric) or (kind != "bool" and isinstance(value, bool))):
            raise InvalidOptionError(f"qp_options[{key!r}] = {value!r} must be a {kind} for proxqp")


_CHECKERS: dict[str, Callable[[Mapping[str, Any]], None]] = {
    "clarabel": _check_clarabel,
    "osqp": _check_osqp,
    "piqp": _check_piqp,
    "proxqp": _check_proxqp,
}


def check_qp_options(solver: str, options: Mapping[str, Any]) -> None:
    """Check ``qp_options`` for the backend ``solver``; :class:`InvalidOptionError` naming the key.

    What is checked, by backend:

    - ``clarabel``, ``piqp``, ``osqp``: each key is assigned to a fresh settings object of
      the backend (``clarabel.DefaultSettings()``, ``piqp.SparseSolver().settings``,
      OSQP's ``OSQPSettings`` plus the names ``osqp.OSQP.update_settings`` handles), so an
      unknown name or a value of the wrong type raises here, not at the first solve
      (PIQP would otherwise ignore an unknown name silently);
    - ``proxqp``: names against the keyword arguments of ``proxsuite.proxqp.sparse.solve``,
      numeric and boolean types against their annotations;
    - any other backend: when its qpsolvers function takes no ``**kwargs``, names against
      its explicit parameters; otherwise only that the keys are strings.

    ``initvals`` and ``verbose`` (handled by qpsolvers for every backend) are accepted.
    """
    if not isinstance(options, Mapping):
        raise InvalidOptionError(f"qp_options must be a dict, got {type(options).__name__}")
    for key in options:
        if not isinstance(key, str):
            raise InvalidOptionError(f"qp_options keys must be strings, got {key!r}")
    for key, value in options.items():
        if isinstance(value, float) and math.isnan(value):
            raise InvalidOptionError(f"qp_options[{key!r}] is NaN")
    checker = _CHECKERS.get(solver)
    if checker is not None:
        checker(options)
        return
    function = qpsolvers.solvers.solve_function.get(solver)
    if function is None:
        return
    params = inspect.signature(function).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    for key in options:
        if key not in params or key == "problem":
            raise InvalidOptionError(f"qp_options key {key!r} is not accepted by the {solver} backend")
