r"""Any qpsolvers backend as a :class:`~quadrotor_lib.engine.solver.qp.interface.QPSolver` (Clarabel by default).

All the project knows of the backends is here: defaults accurate enough for the SQP
(:data:`BACKEND_DEFAULT_OPTIONS`), Clarabel's tolerances and regularization adapted to the SQP's KKT
residual, failed solves (:data:`BACKEND_FAILURES`), the checks of its settings (:func:`check_qp_options`).
Every QP goes through :func:`qpsolvers.solve_problem` as

.. math::

    \min_{d, s}\ \tfrac12 d^\top H d + q^\top d + \rho\,\mathbf 1^\top s \quad\text{s.t.}\quad
    G [d; s] \le h,\ C d = b,

one row of :math:`G` per bound row in the QP, one slack per soft row. A failed solve (a qpsolvers
``SolverError`` or ``ProblemError``, a documented backend failure, a non-finite or inaccurate step) is
a :class:`~quadrotor_lib.engine.solver.qp.status.QPStatus`; a bad option (``ParamError``) or a bug propagates.
"""

from __future__ import annotations

import importlib
import inspect
import math
import re
import time
import warnings
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

from ..errors import InvalidOptionError
from .interface import QPData, QPEffort, QPSolution, QPSolver
from .status import QPStatus

__all__ = ["BACKEND_DEFAULT_OPTIONS", "BACKEND_FAILURES", "QpsolversSolver", "check_qp_options", "pad_columns"]

# first-order backends stop at 1e-3..1e-5 by default, too loose for the SQP's equality-residual check;
# Clarabel's presolve only removes rows with infinite bounds, which the QP never has
BACKEND_DEFAULT_OPTIONS: dict[str, dict] = {
    "clarabel": {"presolve_enable": False},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9},
    "proxqp": {"eps_abs": 1e-9},
}
# exceptions a backend raises for a failed solve: (module, attribute) resolved lazily, or builtin classes
BACKEND_FAILURES: dict[str, tuple[type[BaseException] | tuple[str, str], ...]] = {
    "osqp": (("osqp", "OSQPException"),), "quadprog": (ValueError,), "cvxopt": (ValueError, ArithmeticError)}
_GENERIC_KEYS = frozenset({"initvals", "verbose"})  # handled by qpsolvers for every backend
_EQUALITY_TOL = 1e-6  # a step whose equality residual exceeds this times 1 + max |b| is rejected


class QpsolversSolver(QPSolver):
    """The QP by the qpsolvers backend ``name`` with ``options`` (checked; defaults above added).

    ``adaptive_tolerance`` (Clarabel): gap and feasibility tolerances
    :math:`\\mathrm{clip}(10^{-2}\\,\\mathrm{kkt}, 10^{-10}, 10^{-8})`, tight near the SQP's solution, and the
    static regularization :math:`\\mathrm{clip}(10^{-4}\\,\\mathrm{kkt}, 10^{-12}, 10^{-8})`.
    Every bound row enters the QP.
    """

    def __init__(self, name: str = "clarabel", options: Mapping[str, Any] | None = None, *,
                 adaptive_tolerance: bool = True) -> None:
        check_qp_options(name, {} if options is None else options)
        options = dict(options or {})
        for key, value in BACKEND_DEFAULT_OPTIONS.get(name, {}).items():
            options.setdefault(key, value)
        self.name, self.options = name, options
        self.adaptive = adaptive_tolerance and name == "clarabel"

    def solve(self, data: QPData) -> QPSolution:
        t0 = time.perf_counter()
        return self._solve_rows(data, self._kwargs(data)).timed(time.perf_counter() - t0)

    def _kwargs(self, data: QPData) -> dict:
        kwargs = dict(self.options)
        if self.adaptive:  # the regularization two orders below the accuracy asked (at most Clarabel's default)
            tol, reg = (float(np.clip(c * data.kkt_residual, lo, 1e-8)) for c, lo in ((1e-2, 1e-10), (1e-4, 1e-12)))
            adapted = {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol, "tol_ktratio": 1e-6}
            kwargs = {**adapted, "static_regularization_constant": reg, **kwargs}
        if data.time_limit is not None and self.name == "clarabel":
            kwargs["time_limit"] = min(float(kwargs.get("time_limit", np.inf)), max(data.time_limit, 1e-6))
        return kwargs

    def _solve_rows(self, data: QPData, kwargs: dict) -> QPSolution:
        qp = data.qp
        G, h, q_s = _inequalities(data)
        n_s = q_s.size
        problem = qpsolvers.Problem(pad_columns(data.hessian_csc, n_s, square=True),
                                    np.concatenate([data.gradient, q_s]), G, h, pad_columns(data.jacobian_csc, n_s),
                                    data.rhs)
        sol, status, messages = _guarded_call(self.name, problem, kwargs)
        out = QPSolution(QPStatus.FAILED, status, method=self.name, rows=qp.n_bounds, effort=QPEffort(solves=1),
                         warnings=tuple(messages))
        if sol is None:
            return replace(out, status=QPStatus.INFEASIBLE) if _primal_infeasible(status) else out
        d = sol.x[: qp.n_w]
        eq_res = np.abs(data.jacobian_csc @ d - data.rhs).max(initial=0.0)
        curvature = data.curvature(d)
        if eq_res > _EQUALITY_TOL * (1.0 + np.abs(data.rhs).max(initial=0.0)) or curvature is not None:
            return replace(out, status=QPStatus.REJECTED, reason=f"{status} (rejected: equality residual "
                           f"{eq_res:.1e}" + (f", {curvature})" if curvature else ")"))
        z_sol = np.asarray(sol.z, dtype=float) if sol.z is not None else np.zeros(0)
        z = np.maximum(z_sol[: qp.n_bounds], 0.0) if z_sol.size else np.zeros(qp.n_bounds)
        return replace(out, status=QPStatus.SOLVED, step=d, z=z, slack=sol.x[qp.n_w :],
                       lam=np.asarray(sol.y, dtype=float).reshape(qp.N + 1, qp.nx),
                       active=z > 1e-6 * max(1.0, float(z.max(initial=0.0))))


def _inequalities(data: QPData):
    """``G [d; s] <= h`` for every bound row, one slack per soft row priced ``rho``: ``(G, h, q_slack)``."""
    qp, n_r = data.qp, data.qp.n_bounds
    if n_r == 0:
        return None, None, np.empty(0)
    soft_rows = np.flatnonzero(qp.bound_soft)
    n_s = soft_rows.size
    r = [np.arange(n_r), soft_rows, n_r + np.arange(n_s)]
    c = [qp.bound_var, qp.n_w + np.arange(n_s), qp.n_w + np.arange(n_s)]
    v = [qp.bound_sign, -np.ones(n_s), -np.ones(n_s)]
    G = sp.csc_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))), shape=(n_r + n_s, qp.n_w + n_s))
    return G, np.concatenate([data.gaps, np.zeros(n_s)]), np.full(n_s, data.soft_price)


def pad_columns(M: sp.csc_matrix, n_extra: int, square: bool = False) -> sp.csc_matrix:
    """Append ``n_extra`` empty columns (and rows, if ``square``) to a CSC matrix."""
    if n_extra == 0:
        return M
    indptr = np.concatenate([M.indptr, np.full(n_extra, M.indptr[-1], dtype=M.indptr.dtype)])
    shape = (M.shape[0] + (n_extra if square else 0), M.shape[1] + n_extra)
    return sp.csc_matrix((M.data, M.indices, indptr), shape=shape)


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


def _guarded_call(solver: str, problem: qpsolvers.Problem, options: Mapping[str, Any]):
    """``(solution or None, status text, warnings)`` of one backend call; Clarabel's ``AlmostSolved`` counts
    as found (the step is checked afterwards), a non-finite ``x`` does not."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            solution = qpsolvers.solve_problem(problem, solver=solver, **options)
        except _failure_types(solver) as exn:
            return None, f"{type(exn).__name__}: {exn}", [str(w.message) for w in caught]
    messages = [str(w.message) for w in caught]
    extras = solution.extras or {}
    status = extras.get("status")
    if status is None:
        status = getattr(extras.get("info"), "status", None)
    status = str(status) if status is not None else ("found" if solution.found else "failed")
    found = solution.found or status == "AlmostSolved"
    if not found or solution.x is None or not np.all(np.isfinite(solution.x)):
        return None, status, messages
    return solution, status, messages


def _primal_infeasible(status: str) -> bool:
    """True for a backend status saying the QP has no feasible point (not "dual infeasible")."""
    text = status.lower().replace("_", " ").replace("primalinfeasible", "primal infeasible")
    return "primal infeasible" in text


# ----------------------------------------------------------------------------- option checks


def _settings_object(solver: str) -> tuple[object, frozenset] | None:
    """A fresh settings object of the backend and the keys it does not hold, or None (no such object)."""
    if solver == "clarabel":
        import clarabel

        return clarabel.DefaultSettings(), _GENERIC_KEYS
    if solver == "piqp":
        import piqp

        return piqp.SparseSolver().settings, _GENERIC_KEYS | {"backend"}
    if solver == "osqp":
        import osqp

        # names osqp.OSQP.update_settings and qpsolvers handle besides the settings struct
        extra = {"rho", "solver_type", "cg_preconditioner", "polish", "warm_start", "raise_error"}
        return osqp.OSQP().ext.OSQPSettings(), _GENERIC_KEYS | extra
    return None


def _check_by_setattr(solver: str, settings: object, options: Mapping[str, Any], skip: frozenset) -> None:
    for key, value in options.items():
        if key in skip:
            continue
        try:
            setattr(settings, key, value)
        except AttributeError as exn:
            raise InvalidOptionError(f"{key!r} is not a {solver} setting") from exn
        except (TypeError, ValueError, OverflowError) as exn:
            raise InvalidOptionError(
                f"{solver} setting {key!r} = {value!r} has the wrong type: {str(exn).splitlines()[0]}"
            ) from exn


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
            raise InvalidOptionError(f"{key!r} is not a proxqp setting; known: {sorted(params)}")
        kind = params[key].split(" |")[0]
        numeric = {"float": (int, float), "int": (int,), "bool": (bool,)}.get(kind)
        if numeric and (not isinstance(value, numeric) or (kind != "bool" and isinstance(value, bool))):
            raise InvalidOptionError(f"proxqp setting {key!r} = {value!r} must be a {kind}")


def check_qp_options(solver: str, options: Mapping[str, Any]) -> None:
    """Check the settings ``options`` of the backend ``solver``; :class:`InvalidOptionError` naming the key.

    Clarabel, PIQP, OSQP: each key is assigned to a fresh settings object of the backend (an unknown
    name or a wrong type raises here, not at the first solve; PIQP would ignore an unknown name);
    ProxQP: names and numeric types against the signature of ``proxqp.sparse.solve``; any other
    backend: names against its qpsolvers function when that takes no ``**kwargs``.
    """
    if not isinstance(options, Mapping):
        raise InvalidOptionError(f"the {solver} settings must be a dict, got {type(options).__name__}")
    for key, value in options.items():
        if not isinstance(key, str):
            raise InvalidOptionError(f"the {solver} settings' names must be strings, got {key!r}")
        if isinstance(value, float) and math.isnan(value):
            raise InvalidOptionError(f"{solver} setting {key!r} is NaN")
    if not options:  # nothing to check (the default path, at every SQP solve)
        return
    found = _settings_object(solver)
    if found is not None:
        settings, skip = found
        _check_by_setattr(solver, settings, options, skip)
        return
    if solver == "proxqp":
        _check_proxqp(options)
        return
    function = qpsolvers.solvers.solve_function.get(solver)
    if function is None:
        return
    params = inspect.signature(function).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    for key in options:
        if key not in params or key == "problem":
            raise InvalidOptionError(f"{key!r} is not a setting of the {solver} backend")
