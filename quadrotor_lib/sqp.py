r"""A sparse, globalized SQP solver for :class:`~quadrotor_lib.ocp.OptimalControlProblem`.

Decision vector (stage-interleaved, so every Hessian block is a contiguous block)
:math:`w = [x_0, u_0, x_1, u_1, \dots, x_{N-1}, u_{N-1}, x_N]`. At the iterate
:math:`(w, \lambda)` each iteration solves the QP

.. math::

    \min_{d}\; \tfrac12 d^\top H d + \nabla J(w)^\top d
    \quad\text{s.t.}\quad
    d_{x_0} = \hat x_0 - x_0,\quad
    d_{x_{k+1}} - A_k d_{x_k} - B_k d_{u_k} = F(x_k, u_k) - x_{k+1},\quad
    \underline w \le w + d \le \overline w,

with :math:`A_k, B_k` the dynamics Jacobians, through :func:`qpsolvers.solve_problem`
(Clarabel by default, any qpsolvers backend by name). Soft state bounds add one slack
per bounded entry with the exact L1 weight :math:`\rho` (an elastic QP).

**Hessian.** ``hessian="exact"`` (default) uses the Lagrangian Hessian
:math:`H = \nabla^2 J - \sum_k \nabla^2 (\lambda_{k+1}^\top F)(x_k, u_k)`, block diagonal
by stage. Its stage blocks are often indefinite while the QP is still convex on the
constraint null space, so the step is accepted by an inertia-free curvature test,
:math:`d^\top H d \ge \kappa \|d\|^2`; when the test (or the QP solver) fails, the
iteration is redone with the Gauss-Newton Hessian :math:`H = \nabla^2 J` (the cost
Hessian, convex by construction). ``"gauss-newton"`` uses the latter throughout. On the
looping the exact Hessian needs 4 iterations where Gauss-Newton needs 10 (it converges
only linearly because the reference is not dynamically feasible), so it is the default.

**Globalization.** Backtracking (Armijo) line search on the exact L1 merit function
:math:`\phi_\mu(w) = J(w) + \mu\,(\|c(w)\|_1 + \|\text{bound violation}\|_1)`. The
penalty is set from the QP multipliers, :math:`\mu \ge \text{margin}\cdot\|(\lambda, z)\|_\infty`
(soft rows excluded); it is raised at once when too small and relaxed halfway towards
that value when larger, so one early spike cannot freeze the line search later.

**Convergence** on KKT measures at :math:`(w, \lambda, z)`: primal infeasibility
(dynamics defects and bound violation, inf-norm) :math:`\le` ``tol_primal`` and either
stationarity :math:`\|\nabla J + \nabla c\,\lambda + G^\top z\|_\infty` and
complementarity :math:`\le` ``tol_stationarity``, or a full step of inf-norm
:math:`\le` ``tol_step``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import qpsolvers
import scipy.sparse as sp

from .ocp import OptimalControlProblem

__all__ = ["SQPOptions", "SQPIteration", "SQPResult", "OCPQP", "solve_sqp", "BACKEND_DEFAULT_OPTIONS"]


@dataclass(frozen=True)
class SQPOptions:
    """Settings of :func:`solve_sqp`.

    Attributes
    ----------
    max_iterations : int
        Maximum number of SQP iterations (each solves one to three QPs).
    tol_primal : float
        Tolerance on the primal infeasibility (inf-norm).
    tol_stationarity : float
        Tolerance on stationarity and complementarity (inf-norm).
    tol_step : float
        Converged also when a full step has inf-norm below this (and primal is met).
    hessian : {"exact", "gauss-newton"}
        Hessian approximation (``"exact"`` needs ``problem.dynamics_hessian``).
    qp_solver : str
        qpsolvers backend name (``"clarabel"``, ``"osqp"``, ``"piqp"``, ``"proxqp"``...).
    qp_options : dict
        Extra keyword arguments for the backend.
    adaptive_qp_tolerance : bool
        For Clarabel: loose QP tolerances far from the solution, tight near it.
    line_search : bool
        Globalize with the merit line search; ``False`` takes full steps (real-time iteration).
    armijo, backtracking, min_step_length : float
        Sufficient-decrease constant, step shrink factor, smallest step tried.
    penalty_margin : float
        Merit penalty is kept at least ``penalty_margin`` times the largest multiplier.
    bound_screening : float or None
        Bound rows whose gap exceeds this fraction of their scale are left out of the QP
        (and added back if the step would violate them); ``None`` keeps every row.
    curvature_threshold : float
        Exact-Hessian steps need :math:`d^\\top H d \\ge` this times :math:`\\|d\\|^2`.
    verbose : bool
        Print one line per iteration.
    """

    max_iterations: int = 100
    tol_primal: float = 1e-8
    tol_stationarity: float = 1e-6
    tol_step: float = 1e-9
    hessian: str = "exact"
    qp_solver: str = "clarabel"
    qp_options: dict = field(default_factory=dict)
    adaptive_qp_tolerance: bool = True
    line_search: bool = True
    armijo: float = 1e-4
    backtracking: float = 0.5
    min_step_length: float = 1e-8
    penalty_margin: float = 2.0
    bound_screening: float | None = 0.05
    curvature_threshold: float = 1e-8
    verbose: bool = False

    def __post_init__(self) -> None:
        if self.hessian not in ("exact", "gauss-newton"):
            raise ValueError(f"hessian must be 'exact' or 'gauss-newton', got {self.hessian!r}")
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int | np.integer) or (
            self.max_iterations < 1
        ):
            raise ValueError(f"max_iterations must be an integer >= 1, got {self.max_iterations!r}")
        for name in ("tol_primal", "tol_stationarity", "tol_step", "min_step_length"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not 0 < self.backtracking < 1:
            raise ValueError(f"backtracking must be in (0, 1), got {self.backtracking!r}")
        if not 0 < self.armijo < 1:
            raise ValueError(f"armijo must be in (0, 1), got {self.armijo!r}")
        if not self.penalty_margin >= 1:
            raise ValueError(f"penalty_margin must be >= 1, got {self.penalty_margin!r}")
        if not self.curvature_threshold >= 0:
            raise ValueError(f"curvature_threshold must be >= 0, got {self.curvature_threshold!r}")
        if self.bound_screening is not None and not self.bound_screening >= 0:
            raise ValueError(f"bound_screening must be >= 0 or None, got {self.bound_screening!r}")
        if self.qp_solver not in qpsolvers.available_solvers:
            raise ValueError(
                f"qp_solver {self.qp_solver!r} is not an installed qpsolvers backend; "
                f"available: {sorted(qpsolvers.available_solvers)}"
            )


@dataclass
class SQPIteration:
    """Statistics of one SQP iteration (measured at the iterate the QP was built on)."""

    iteration: int
    cost: float
    merit: float
    primal_infeasibility: float
    stationarity: float
    complementarity: float
    kkt_residual: float
    step_norm: float
    step_length: float
    penalty: float
    qp_status: str
    qp_solves: int
    qp_rows: int
    hessian_fallback: bool
    qp_time: float
    assembly_time: float
    line_search_time: float


@dataclass
class SQPResult:
    """Outcome of :func:`solve_sqp`.

    Attributes
    ----------
    states, controls : ndarray
        Final iterate, shapes (N+1, nx) and (N, nu).
    converged : bool
        True when the KKT tolerances are met.
    status : str
        ``"converged"``, ``"max_iterations"``, ``"line_search_failed"``,
        ``"qp_infeasible"``, ``"qp_failed"`` or ``"nonfinite"``.
    message : str
        Human-readable detail of the status.
    iterations : int
        Number of SQP iterations (steps taken from a solved QP).
    cost : float
        Objective at the final iterate.
    primal_infeasibility, stationarity : float
        KKT measures at the final iterate.
    costates : ndarray, shape (N+1, nx)
        Multipliers of :math:`x_0 = \\hat x_0` and of the dynamics.
    state_bound_multipliers, control_bound_multipliers : ndarray
        Bound multipliers, shapes (N+1, nx) and (N, nu); positive where an upper bound
        is active, negative where a lower bound is.
    history : list of SQPIteration
    solve_time : float
        Wall time of the whole call in s.
    """

    states: np.ndarray
    controls: np.ndarray
    converged: bool
    status: str
    message: str
    iterations: int
    cost: float
    primal_infeasibility: float
    stationarity: float
    costates: np.ndarray
    state_bound_multipliers: np.ndarray
    control_bound_multipliers: np.ndarray
    history: list[SQPIteration]
    solve_time: float
    qp_solver: str = "clarabel"

    def history_array(self, name: str) -> np.ndarray:
        """One statistic of :attr:`history` as an array, e.g. ``history_array("qp_time")``."""
        return np.array([getattr(it, name) for it in self.history], dtype=float)

    def time_breakdown(self) -> dict[str, float]:
        """Total time spent in QP solves, QP assembly, line search and elsewhere (s)."""
        qp = float(self.history_array("qp_time").sum())
        asm = float(self.history_array("assembly_time").sum())
        ls = float(self.history_array("line_search_time").sum())
        return {"qp": qp, "assembly": asm, "line_search": ls, "other": max(0.0, self.solve_time - qp - asm - ls)}

    def __repr__(self) -> str:
        return (
            f"SQPResult(status={self.status!r}, iterations={self.iterations}, cost={self.cost:.6g}, "
            f"primal_infeasibility={self.primal_infeasibility:.2e}, stationarity={self.stationarity:.2e})"
        )


class OCPQP:
    """Sparsity structure and fast assembly of the SQP subproblem of an OCP.

    The structure (sizes, which bounds are finite, hard or soft) is fixed at
    construction; :meth:`assemble` then only fills value arrays, so an MPC can build one
    ``OCPQP`` and reuse it at every control step.
    """

    def __init__(self, problem: OptimalControlProblem) -> None:
        N, nx, nu = problem.horizon, problem.nx, problem.nu
        self.N, self.nx, self.nu = N, nx, nu
        ns = nx + nu
        self.n_w = N * ns + nx
        idx = np.arange(self.n_w)
        self.x_idx = np.concatenate([idx[: N * ns].reshape(N, ns)[:, :nx], idx[N * ns :][None]], axis=0)
        self.u_idx = idx[: N * ns].reshape(N, ns)[:, nx:]
        self.soft = problem.state_bound_penalty is not None

        # Hessian: block diagonal, dense blocks (N blocks of ns, one terminal of nx).
        blk = np.arange(ns)
        h_indices = [np.tile(k * ns + blk, ns) for k in range(N)] + [np.tile(N * ns + np.arange(nx), nx)]
        self._h_indices = np.concatenate(h_indices).astype(np.int32)
        self._h_indptr = np.concatenate(
            [np.arange(N * ns) * ns, N * ns * ns + np.arange(nx + 1) * nx]
        ).astype(np.int32)

        # Equality Jacobian: columns of x_k (k<N) hold [1 at row k*nx+i, -A_k[:, i]],
        # columns of u_k hold -B_k[:, j], columns of x_N hold a single 1.
        rows_x = np.concatenate(
            [np.arange(nx)[:, None], nx + np.tile(np.arange(nx), (nx, 1))], axis=1
        )  # (nx, 1+nx): row offsets for column i of x_k
        rows_u = nx + np.tile(np.arange(nx), (nu, 1))  # (nu, nx)
        per_stage_rows = np.concatenate([rows_x.ravel(), rows_u.ravel()])
        self._c_stage_nnz = per_stage_rows.size
        c_indices = (np.arange(N)[:, None] * nx + per_stage_rows[None, :]).ravel()
        c_indices = np.concatenate([c_indices, N * nx + np.arange(nx)])
        col_nnz = np.concatenate([np.full(nx, 1 + nx), np.full(nu, nx)])
        col_nnz = np.concatenate([np.tile(col_nnz, N), np.ones(nx, dtype=int)])
        self._c_indices = c_indices.astype(np.int32)
        self._c_indptr = np.concatenate([[0], np.cumsum(col_nnz)]).astype(np.int32)
        self.n_eq = (N + 1) * nx

        self.bound_var, self.bound_sign, self.bound_value, self.bound_scale, self.bound_soft = self._bound_rows(problem)
        self.n_bounds = self.bound_var.size

    def _bound_rows(self, problem: OptimalControlProblem):
        """One row per finite bound, ``sign * w[var] <= sign * value`` (upper: +1): var, sign, value, scale, soft."""
        ul, uh = problem.control_bounds()
        xl, xh = problem.state_bounds()
        var, sign, value, scale, soft = [], [], [], [], []
        # state bounds at k = 0 are left out: x_0 is fixed to the (checked) initial state
        for idx, lo, hi, is_soft in ((self.u_idx, ul, uh, False), (self.x_idx[1:], xl[1:], xh[1:], self.soft)):
            idx, lo, hi = idx.ravel(), np.asarray(lo).ravel(), np.asarray(hi).ravel()
            width = np.where(np.isfinite(hi - lo), hi - lo, 1.0 + np.abs(np.where(np.isfinite(lo), lo, hi)))
            for bound, sgn in ((hi, 1.0), (lo, -1.0)):
                keep = np.isfinite(bound)
                var.append(idx[keep])
                sign.append(np.full(keep.sum(), sgn))
                value.append(bound[keep])
                scale.append(width[keep])
                soft.append(np.full(keep.sum(), is_soft))
        return (np.concatenate(var).astype(int), np.concatenate(sign), np.concatenate(value), np.concatenate(scale),
                np.concatenate(soft).astype(bool))

    def update_bounds(self, problem: OptimalControlProblem) -> None:
        """Take new bound *values* from ``problem`` (same finite pattern, see ``OptimalControlProblem.update``)."""
        var, sign, value, scale, _ = self._bound_rows(problem)
        if not (np.array_equal(var, self.bound_var) and np.array_equal(sign, self.bound_sign)):
            raise ValueError("the problem's bounds changed which entries are finite; build a new OCPQP")
        self.bound_value, self.bound_scale = value, scale

    # ----------------------------------------------------------------- packing
    def pack(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Stack states and controls into the interleaved vector :math:`w`."""
        w = np.empty(self.n_w)
        w[self.x_idx] = X
        w[self.u_idx] = U
        return w

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`pack`."""
        return w[self.x_idx], w[self.u_idx]

    # ----------------------------------------------------------------- pieces
    def hessian_blocks(self, problem: OptimalControlProblem, X, U, lam, exact: bool) -> np.ndarray:
        """Stage blocks (N, nx+nu, nx+nu) of the Lagrangian Hessian (``exact``) or of the
        cost alone (Gauss-Newton)."""
        nx = self.nx
        blocks = np.zeros((self.N, nx + self.nu, nx + self.nu))
        blocks[:, :nx, :nx] = 2.0 * problem.Q
        blocks[:, nx:, nx:] = 2.0 * problem.R
        if exact:
            blocks -= problem.dynamics_hessian(X[:-1], U, lam[1:])
        return blocks

    def hessian_matrix(self, problem: OptimalControlProblem, blocks: np.ndarray) -> sp.csc_matrix:
        """Sparse block-diagonal Hessian (n_w, n_w) from the stage blocks."""
        data = np.concatenate([blocks.ravel(), (2.0 * problem.Q_terminal).ravel()])
        return sp.csc_matrix((data, self._h_indices, self._h_indptr), shape=(self.n_w, self.n_w))

    def constraint_jacobian(self, A: np.ndarray, B: np.ndarray) -> sp.csc_matrix:
        """Jacobian of the equality constraints with respect to :math:`w`."""
        N, nx = self.N, self.nx
        stage = np.empty((N, self._c_stage_nnz))
        xcols = np.empty((N, nx, 1 + nx))
        xcols[:, :, 0] = 1.0
        xcols[:, :, 1:] = -np.swapaxes(A, 1, 2)
        stage[:, : nx * (1 + nx)] = xcols.reshape(N, -1)
        stage[:, nx * (1 + nx) :] = -np.swapaxes(B, 1, 2).reshape(N, -1)
        data = np.concatenate([stage.ravel(), np.ones(nx)])
        return sp.csc_matrix((data, self._c_indices, self._c_indptr), shape=(self.n_eq, self.n_w))

    def gradient(self, problem: OptimalControlProblem, X, U) -> np.ndarray:
        """Gradient of the tracking cost with respect to :math:`w`."""
        g = np.empty(self.n_w)
        gx = 2.0 * (X - problem.x_ref) @ problem.Q
        gx[-1] = 2.0 * (X[-1] - problem.x_ref[-1]) @ problem.Q_terminal
        g[self.x_idx] = gx
        g[self.u_idx] = 2.0 * (U - problem.u_ref) @ problem.R
        return g

    def bound_gaps(self, w: np.ndarray) -> np.ndarray:
        """Gap of every bound row at ``w`` (>= 0 when satisfied), shape (n_bounds,)."""
        return self.bound_sign * (self.bound_value - w[self.bound_var])

    def hard_violation(self, w: np.ndarray) -> np.ndarray:
        """Violation of the hard bounds at ``w``, one entry per hard bound row."""
        return np.maximum(0.0, -self.bound_gaps(w)[~self.bound_soft])

    def bound_multipliers(self, z: np.ndarray) -> np.ndarray:
        """Signed bound multipliers per variable of :math:`w` (upper positive, lower negative)."""
        out = np.zeros(self.n_w)
        np.add.at(out, self.bound_var, self.bound_sign * z)
        return out

    def inequalities(self, rows: np.ndarray, gaps: np.ndarray, rho: float):
        """Inequality block ``G [d; s] <= h`` for the bound rows ``rows`` (an index array).

        Soft rows get one slack each, :math:`s \\ge 0`, priced ``rho`` in the objective.
        Returns ``(G, h, q_slack)``; ``G`` is None when ``rows`` is empty.
        """
        n_r = rows.size
        if n_r == 0:
            return None, None, np.empty(0)
        soft_rows = np.flatnonzero(self.bound_soft[rows])
        n_s = soft_rows.size
        r = [np.arange(n_r), soft_rows, n_r + np.arange(n_s)]
        c = [self.bound_var[rows], self.n_w + np.arange(n_s), self.n_w + np.arange(n_s)]
        v = [self.bound_sign[rows], -np.ones(n_s), -np.ones(n_s)]
        G = sp.csc_matrix(
            (np.concatenate(v), (np.concatenate(r), np.concatenate(c))), shape=(n_r + n_s, self.n_w + n_s)
        )
        h = np.concatenate([gaps[rows], np.zeros(n_s)])
        return G, h, np.full(n_s, rho)


def _pad_columns(M: sp.csc_matrix, n_extra: int, square: bool = False) -> sp.csc_matrix:
    """Append ``n_extra`` empty columns (and rows, if ``square``) to a CSC matrix."""
    if n_extra == 0:
        return M
    indptr = np.concatenate([M.indptr, np.full(n_extra, M.indptr[-1], dtype=M.indptr.dtype)])
    shape = (M.shape[0] + (n_extra if square else 0), M.shape[1] + n_extra)
    return sp.csc_matrix((M.data, M.indices, indptr), shape=shape)


def _qp_status(solution) -> str:
    status = solution.extras.get("status") if solution.extras else None
    if status is None:
        info = solution.extras.get("info") if solution.extras else None
        status = getattr(info, "status", None)
    return str(status) if status is not None else ("found" if solution.found else "failed")


# First-order backends stop at 1e-3..1e-5 by default, far too loose for the SQP's
# equality-residual check; these defaults make them usable by name (override in qp_options).
BACKEND_DEFAULT_OPTIONS: dict[str, dict] = {
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9},
    "proxqp": {"eps_abs": 1e-9},
}


def _clarabel_tolerances(kkt: float) -> dict:
    tol = float(np.clip(1e-2 * kkt, 1e-10, 1e-8))
    return {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol, "tol_ktratio": 1e-6}


@dataclass
class _Subproblem:
    d: np.ndarray
    lam: np.ndarray
    z: np.ndarray  # multipliers of all bound rows (zero for screened-out rows)
    slack: np.ndarray
    status: str
    solves: int
    rows: int
    fallback: bool
    time: float


def _solve_qp(opts: SQPOptions, P, q, G, h, C, b, qp_kwargs):
    """One qpsolvers call; returns (solution or None, status string)."""
    problem = qpsolvers.Problem(P, q, G, h, C, b)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = qpsolvers.solve_problem(problem, solver=opts.qp_solver, **qp_kwargs)
    except Exception as exn:  # a backend error becomes a status, never an exception
        return None, f"{type(exn).__name__}: {exn}"
    status = _qp_status(sol)
    if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
        return None, status
    return sol, status


def _check_callbacks(problem: OptimalControlProblem, X: np.ndarray, U: np.ndarray, exact: bool) -> None:
    """Call the user's dynamics callbacks once and check the shapes they return."""
    N, nx, nu = problem.horizon, problem.nx, problem.nu
    expected = {
        "dynamics": (problem.dynamics(X[:-1], U), [(N, nx)]),
        "dynamics_jacobians": (problem.dynamics_jacobians(X[:-1], U), [(N, nx, nx), (N, nx, nu)]),
    }
    if exact:
        H = problem.dynamics_hessian(X[:-1], U, np.zeros((N, nx)))
        expected["dynamics_hessian"] = ((H,), [(N, nx + nu, nx + nu)])
    for name, (out, shapes) in expected.items():
        outs = (out,) if isinstance(out, np.ndarray) else tuple(out)
        got = [np.shape(o) for o in outs]
        if got != shapes:
            raise ValueError(f"problem.{name} must return arrays of shapes {shapes} for N={N} stages, got {got}")


def _subproblem(qp: OCPQP, problem, opts, blocks_fn, grad, C, defects, gaps, kkt) -> _Subproblem:
    """Solve the SQP subproblem, with bound screening and Hessian safeguards.

    Bound screening: only bound rows whose gap is below ``bound_screening`` times their
    scale enter the QP. A QP solution that violates a screened-out row is solved again
    with every row, so the returned step
    solves the QP with *all* bounds (a solution of a relaxation that is feasible for
    the full QP is optimal for it).

    Hessian: the exact Hessian is used as is when the step has positive curvature
    (:math:`d^\\top H d \\ge \\kappa \\|d\\|^2`, an inertia-free test) and the QP solver
    succeeds; otherwise the QP is solved again with the Gauss-Newton Hessian.
    """
    t0 = time.perf_counter()
    rho = problem.state_bound_penalty or 0.0
    b = -defects.ravel()
    qp_kwargs = dict(opts.qp_options)
    for key, value in BACKEND_DEFAULT_OPTIONS.get(opts.qp_solver, {}).items():
        qp_kwargs.setdefault(key, value)
    if opts.qp_solver == "clarabel" and opts.adaptive_qp_tolerance:
        for key, value in _clarabel_tolerances(kkt).items():
            qp_kwargs.setdefault(key, value)
    if opts.bound_screening is None:
        in_qp = np.ones(qp.n_bounds, dtype=bool)
    else:
        in_qp = gaps <= opts.bound_screening * qp.bound_scale
    exact = opts.hessian == "exact"
    solves = 0
    status = "not solved"
    while True:
        P = qp.hessian_matrix(problem, blocks_fn(exact))
        rows = np.flatnonzero(in_qp)
        G, h, q_s = qp.inequalities(rows, gaps, rho)
        n_s = q_s.size
        sol, status = _solve_qp(
            opts, _pad_columns(P, n_s, square=True), np.concatenate([grad, q_s]), G, h, _pad_columns(C, n_s), b,
            qp_kwargs,
        )
        solves += 1
        ok = sol is not None
        if ok:
            d = sol.x[: qp.n_w]
            eq_res = np.abs(C @ d - b).max(initial=0.0)
            curvature = float(d @ (P @ d))
            # the curvature test guards the exact Hessian only (Gauss-Newton is convex already)
            ok = eq_res <= 1e-6 * (1.0 + np.abs(b).max(initial=0.0)) and (
                not exact or curvature >= opts.curvature_threshold * float(d @ d)
            )
            if not ok:
                status = f"{status} (rejected: equality residual {eq_res:.1e}, curvature {curvature:.1e})"
        if not ok:
            if exact:
                exact = False
                continue
            break
        # rows left out of the QP must hold at the new point
        out = np.flatnonzero(~in_qp)
        if out.size:
            new_gap = gaps[out] - qp.bound_sign[out] * d[qp.bound_var[out]]
            violated = out[new_gap < -1e-9 * (1.0 + qp.bound_scale[out])]
            if violated.size:
                # one more solve with every row (so at most 3 QPs with the Hessian fallback)
                in_qp[:] = True
                continue
        z = np.zeros(qp.n_bounds)
        z_sol = np.asarray(sol.z, dtype=float) if sol.z is not None else np.zeros(0)
        z[rows] = np.maximum(z_sol[: rows.size], 0.0) if z_sol.size else 0.0
        slack = sol.x[qp.n_w :]
        return _Subproblem(d, np.asarray(sol.y, dtype=float).reshape(qp.N + 1, qp.nx), z, slack, status, solves,
                           rows.size, not exact and opts.hessian == "exact", time.perf_counter() - t0)
    return _Subproblem(None, None, None, None, status, solves, int(in_qp.sum()), True, time.perf_counter() - t0)


def solve_sqp(
    problem: OptimalControlProblem,
    x_guess: np.ndarray | None = None,
    u_guess: np.ndarray | None = None,
    options: SQPOptions | None = None,
    *,
    costate_guess: np.ndarray | None = None,
    qp: OCPQP | None = None,
) -> SQPResult:
    """Solve an :class:`OptimalControlProblem` by sequential quadratic programming.

    Parameters
    ----------
    problem : OptimalControlProblem
        The problem; it is not modified.
    x_guess : ndarray, shape (N+1, nx), optional
        Initial states. Default: roll out ``u_guess`` from ``x0`` (a dynamically
        consistent guess), or ``x_ref`` if that rollout is not finite.
    u_guess : ndarray, shape (N, nu), optional
        Initial controls. Default: ``u_ref`` clipped to the bounds.
    options : SQPOptions, optional
        Solver settings.
    costate_guess : ndarray, shape (N+1, nx), optional
        Initial multipliers of the dynamics (warm start of the exact Hessian).
    qp : OCPQP, optional
        A prebuilt QP structure for this problem's sizes and bounds (reused by MPC).

    Returns
    -------
    SQPResult
        Never raises on a solver failure: the status says what happened.
    """
    t_start = time.perf_counter()
    opts = options or SQPOptions()
    if not isinstance(problem, OptimalControlProblem):
        raise TypeError(f"problem must be an OptimalControlProblem, got {type(problem).__name__}")
    if not isinstance(opts, SQPOptions):
        raise TypeError(f"options must be an SQPOptions, got {type(opts).__name__}")
    exact = opts.hessian == "exact"
    if exact and problem.dynamics_hessian is None:
        raise ValueError("options.hessian='exact' needs problem.dynamics_hessian; use hessian='gauss-newton'")
    N, nx, nu = problem.horizon, problem.nx, problem.nu
    qp = qp or OCPQP(problem)
    if (qp.N, qp.nx, qp.nu) != (N, nx, nu):
        raise ValueError(f"qp structure is for (N, nx, nu)={(qp.N, qp.nx, qp.nu)}, problem has {(N, nx, nu)}")
    ul, uh = problem.control_bounds()

    # ---------------------------------------------------------------- initial guess
    if u_guess is None:
        U = np.clip(problem.u_ref, ul, uh)
    else:
        U = np.asarray(u_guess, dtype=float)
        if U.shape != (N, nu):
            raise ValueError(f"u_guess must have shape ({N}, {nu}), got {U.shape}")
    if x_guess is None:
        with np.errstate(all="ignore"):
            X = problem.rollout(U)
        if not np.all(np.isfinite(X)):
            X = problem.x_ref.copy()
    else:
        X = np.asarray(x_guess, dtype=float)
        if X.shape != (N + 1, nx):
            raise ValueError(f"x_guess must have shape ({N + 1}, {nx}), got {X.shape}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(U))):
        raise ValueError("x_guess and u_guess must be finite (no NaN or inf)")
    lam = np.zeros((N + 1, nx)) if costate_guess is None else np.array(costate_guess, dtype=float)
    if lam.shape != (N + 1, nx):
        raise ValueError(f"costate_guess must have shape ({N + 1}, {nx}), got {lam.shape}")
    z = np.zeros(qp.n_bounds)
    rho_soft = problem.state_bound_penalty or 0.0

    def evaluate(w_: np.ndarray):
        X_, U_ = qp.unpack(w_)
        defects_ = problem.dynamics_defects(X_, U_)
        return X_, U_, defects_, problem.objective(X_, U_), qp.hard_violation(w_)

    def merit(obj_: float, defects_: np.ndarray, viol_: np.ndarray, mu: float) -> float:
        return obj_ + mu * (np.abs(defects_).sum() + viol_.sum())

    w = qp.pack(X, U)
    _check_callbacks(problem, X, U, exact)
    X, U, defects, obj, viol = evaluate(w)
    history: list[SQPIteration] = []
    penalty = 0.0
    status, message = "max_iterations", f"stopped after {opts.max_iterations} iterations"
    primal = stationarity = np.inf
    for it in range(opts.max_iterations + 1):
        t_asm = time.perf_counter()
        if not (np.all(np.isfinite(defects)) and np.isfinite(obj)):
            status, message = "nonfinite", "the dynamics or cost returned NaN/inf at the current iterate"
            break
        A, B = problem.dynamics_jacobians(X[:-1], U)
        C = qp.constraint_jacobian(A, B)
        grad = qp.gradient(problem, X, U)
        gaps = qp.bound_gaps(w)
        # ------------------------------------------------------------ KKT measures at (w, lam, z)
        primal = max(float(np.abs(defects).max()), float(viol.max(initial=0.0)))
        dual = grad + C.T @ lam.ravel() + qp.bound_multipliers(z)
        stationarity = float(np.abs(dual).max())
        comp = z * np.maximum(gaps, 0.0)
        if rho_soft:
            comp = np.where(qp.bound_soft, comp + (rho_soft - z) * np.maximum(-gaps, 0.0), comp)
        complementarity = float(np.abs(comp).max(initial=0.0))
        kkt = max(primal, stationarity, complementarity)
        if primal <= opts.tol_primal and max(stationarity, complementarity) <= opts.tol_stationarity:
            status, message = "converged", "KKT tolerances met"
            break
        last = history[-1] if history else None
        if last is not None and primal <= opts.tol_primal and last.step_length == 1.0 and (
            last.step_norm <= opts.tol_step
        ):
            status, message = "converged", "full step below tol_step with primal feasibility"
            break
        if it == opts.max_iterations:
            break

        def blocks_fn(use_exact: bool, X=X, U=U, lam=lam):
            return qp.hessian_blocks(problem, X, U, lam, use_exact)

        t_qp = time.perf_counter()
        sub = _subproblem(qp, problem, opts, blocks_fn, grad, C, defects, gaps, kkt)
        if sub.d is None:
            status = "qp_infeasible" if "infeasible" in sub.status.lower() else "qp_failed"
            message = f"QP subproblem at iteration {it} not solved by {opts.qp_solver}: {sub.status}"
            history.append(
                SQPIteration(it, obj, merit(obj, defects, viol, penalty), primal, stationarity, complementarity, kkt,
                             np.nan, 0.0, penalty, sub.status, sub.solves, sub.rows, sub.fallback,
                             sub.time, t_qp - t_asm, 0.0)
            )
            break
        d = sub.d
        # ------------------------------------------------------------ merit line search
        t_ls = time.perf_counter()
        # penalty above the multipliers; allowed to relax (halfway) so it cannot run away
        need = opts.penalty_margin * max(np.abs(sub.lam).max(), np.abs(sub.z[~qp.bound_soft]).max(initial=0.0))
        penalty = need if penalty < need else max(need, 0.5 * (penalty + need))
        phi0 = merit(obj, defects, viol, penalty)
        slope = float(grad @ d) - penalty * (np.abs(defects).sum() + viol.sum())
        if rho_soft:
            slope += rho_soft * (sub.slack.sum() - problem.state_bound_violation(X).sum())
        alpha = 1.0
        while True:
            w_new = w + alpha * d
            X_new, U_new, defects_new, obj_new, viol_new = evaluate(w_new)
            phi_new = merit(obj_new, defects_new, viol_new, penalty)
            if not opts.line_search or (
                np.isfinite(phi_new)
                and phi_new <= phi0 + opts.armijo * alpha * min(slope, 0.0) + 1e-12 * max(1.0, abs(phi0))
            ):
                break
            alpha *= opts.backtracking
            if alpha < opts.min_step_length:
                break
        t_ls_end = time.perf_counter()
        history.append(
            SQPIteration(it, obj, phi0, primal, stationarity, complementarity, kkt, float(np.abs(d).max()), alpha,
                         penalty, sub.status, sub.solves, sub.rows, sub.fallback, sub.time, t_qp - t_asm,
                         t_ls_end - t_ls)
        )
        if opts.verbose:
            print(
                f"it {it:3d}  cost {obj:12.6e}  primal {primal:8.2e}  stat {stationarity:8.2e}  "
                f"|d| {np.abs(d).max():8.2e}  alpha {alpha:6.4f}  rows {sub.rows:4d}  qp {1e3 * sub.time:6.2f} ms"
            )
        if alpha < opts.min_step_length:
            status = "line_search_failed"
            message = f"no sufficient merit decrease along the QP step at iteration {it}; kept the last accepted point"
            break
        w, X, U, defects, obj, viol = w_new, X_new, U_new, defects_new, obj_new, viol_new
        lam = lam + alpha * (sub.lam - lam)
        z = z + alpha * (sub.z - z)

    bm = qp.bound_multipliers(z)
    return SQPResult(
        states=X.copy(),
        controls=U.copy(),
        converged=status == "converged",
        status=status,
        message=message,
        iterations=sum(1 for h_ in history if np.isfinite(h_.step_norm)),
        cost=float(obj),
        primal_infeasibility=float(primal) if np.isfinite(primal) else float(np.abs(defects).max()),
        stationarity=float(stationarity),
        costates=lam.copy(),
        state_bound_multipliers=bm[qp.x_idx],
        control_bound_multipliers=bm[qp.u_idx],
        history=history,
        solve_time=time.perf_counter() - t_start,
        qp_solver=opts.qp_solver,
    )
