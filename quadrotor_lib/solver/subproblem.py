r"""One SQP subproblem: bound screening, the Hessian safeguards and the backend calls.

**Bound screening.** Only the bound rows in the working set, or whose gap is below
``bound_screening`` times their scale, enter the QP. A solution of this relaxed QP that
keeps every left-out row satisfied solves the QP with all rows (a minimizer of a
relaxation that is feasible for the full problem is optimal for it); when the step
crosses left-out rows, the QP is solved once more with every row, and the crossed rows
are reported (``crossed``) so that the caller keeps them in its working set.

**Hessian safeguards** for a Lagrangian Hessian (exact or finite differences), whose
stage blocks may be indefinite while the QP is convex on the constraint null space:

1. the step is accepted by an inertia-free curvature test
   :math:`d^\top H d \ge \kappa \|d\|^2`;
2. if the test or the backend fails, an *inertia correction* as in IPOPT: the QP is
   solved again with :math:`H + \delta I`, :math:`\delta` starting at
   ``inertia_delta_init`` (or a third of the last successful :math:`\delta`) and growing
   by ``inertia_delta_growth``, at most ``inertia_max_trials`` times;
3. then the Gauss-Newton Hessian :math:`H = \nabla^2 J` (convex by construction).

An infeasible QP stops at once: its feasible set does not depend on :math:`H`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import qpsolvers

from ..ocp import OptimalControlProblem
from .backend import solve_qp
from .options import SQPOptions
from .qp import OCPQP, pad_columns

__all__ = ["Subproblem", "solve_subproblem"]


@dataclass
class Subproblem:
    """What one subproblem returns: the step (None on failure) and its statistics."""

    d: np.ndarray | None
    lam: np.ndarray | None
    z: np.ndarray | None  # multipliers of all bound rows (zero for rows left out)
    slack: np.ndarray | None
    status: str
    solves: int
    rows: int
    hessian: str
    delta: float
    backend_time: float
    assembly_time: float
    crossed: np.ndarray  # rows left out of the first QP that its step crossed
    warnings: list[str] = field(default_factory=list)

    @property
    def infeasible(self) -> bool:
        """True when the backend reported the QP infeasible."""
        return _primal_infeasible(self.status)


def _primal_infeasible(status: str) -> bool:
    """True for a backend status saying the QP has no feasible point (not "dual infeasible")."""
    text = status.lower().replace("_", " ").replace("primalinfeasible", "primal infeasible")
    return "primal infeasible" in text


def _hessian_schedule(kind: str, opts: SQPOptions, delta_last: float):
    """Yield (kind, delta) pairs in the order they are tried."""
    if kind != "gauss-newton":
        yield kind, 0.0
        delta = max(opts.inertia_delta_init, delta_last / 3.0)
        for _ in range(opts.inertia_max_trials):
            if delta > opts.inertia_delta_max:
                break
            yield kind, delta
            delta *= opts.inertia_delta_growth
    yield "gauss-newton", 0.0


def solve_subproblem(
    qp: OCPQP,
    problem: OptimalControlProblem,
    opts: SQPOptions,
    blocks_fn: Callable[[str], np.ndarray],
    kind: str,
    grad: np.ndarray,
    C,
    defects: np.ndarray,
    gaps: np.ndarray,
    working_set: np.ndarray,
    qp_kwargs: dict,
    delta_last: float = 0.0,
) -> Subproblem:
    """Solve the SQP subproblem with bound screening and the Hessian safeguards (module docstring).

    ``blocks_fn(kind)`` returns the stage blocks of the Hessian of that kind; ``working_set``
    (bool, one per bound row) forces rows into the QP; ``qp_kwargs`` go to the backend.
    """
    t0 = time.perf_counter()
    backend_time = 0.0
    rho = problem.state_bound_penalty or 0.0
    b = -defects.ravel()
    if opts.bound_screening is None:
        in_qp = np.ones(qp.n_bounds, dtype=bool)
    else:
        in_qp = working_set | (gaps <= opts.bound_screening * qp.bound_scale)
    rows = np.flatnonzero(in_qp)
    G, h, q_s = qp.inequalities(rows, gaps, rho)
    n_s = q_s.size
    q = np.concatenate([grad, q_s])
    C_pad = pad_columns(C, n_s)
    b_tol = 1e-6 * (1.0 + np.abs(b).max(initial=0.0))
    blocks_cache: dict[str, np.ndarray] = {}
    solves, status, messages = 0, "not solved", []
    crossed_rows = np.zeros(qp.n_bounds, dtype=bool)
    screening_retry = False
    pending = list(_hessian_schedule(kind, opts, delta_last))
    while pending:
        use, delta = pending.pop(0)
        if use not in blocks_cache:
            blocks_cache[use] = blocks_fn(use)
        P = qp.hessian_matrix(problem, blocks_cache[use], delta)
        t_b = time.perf_counter()
        outcome = solve_qp(opts.qp_solver, qpsolvers.Problem(pad_columns(P, n_s, square=True), q, G, h, C_pad, b),
                           qp_kwargs)
        backend_time += time.perf_counter() - t_b
        solves += 1
        status = outcome.status
        messages += outcome.warnings
        sol = outcome.solution
        if sol is None:
            if _primal_infeasible(status):
                break
            continue
        d = sol.x[: qp.n_w]
        eq_res = np.abs(C @ d - b).max(initial=0.0)
        curvature = float(d @ (P @ d))
        # the curvature test guards the Lagrangian Hessians only (Gauss-Newton is convex already)
        if eq_res > b_tol or (use != "gauss-newton" and curvature < opts.curvature_threshold * float(d @ d)):
            status = f"{status} (rejected: equality residual {eq_res:.1e}, curvature {curvature:.1e})"
            continue
        # rows left out of the QP must hold at the new point
        out = np.flatnonzero(~in_qp)
        if out.size:
            move = qp.bound_sign[out] * d[qp.bound_var[out]]  # decrease of the gap per unit step
            crossed = move > gaps[out] + 1e-9 * (1.0 + qp.bound_scale[out])
            if crossed.any():
                crossed_rows[out[crossed]] = True
                if not screening_retry:
                    # one more solve with every row
                    in_qp = np.ones(qp.n_bounds, dtype=bool)
                    rows = np.arange(qp.n_bounds)
                    G, h, q_s = qp.inequalities(rows, gaps, rho)
                    n_s = q_s.size
                    q = np.concatenate([grad, q_s])
                    C_pad = pad_columns(C, n_s)
                    screening_retry = True
                    pending.insert(0, (use, delta))
                    continue
        z = np.zeros(qp.n_bounds)
        z_sol = np.asarray(sol.z, dtype=float) if sol.z is not None else np.zeros(0)
        if z_sol.size:
            z[rows] = np.maximum(z_sol[: rows.size], 0.0)
        lam = np.asarray(sol.y, dtype=float).reshape(qp.N + 1, qp.nx)
        elapsed = time.perf_counter() - t0
        return Subproblem(d, lam, z, sol.x[qp.n_w :], status, solves, rows.size, use, delta, backend_time,
                          elapsed - backend_time, crossed_rows, messages)
    elapsed = time.perf_counter() - t0
    return Subproblem(None, None, None, None, status, solves, rows.size, "gauss-newton", 0.0, backend_time,
                      elapsed - backend_time, np.zeros(qp.n_bounds, dtype=bool), messages)
