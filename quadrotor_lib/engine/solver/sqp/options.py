r"""Settings of the SQP solver, checked once at construction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidOptionError
from ..qp import QPSolver, qp_method_names

__all__ = ["SQPOptions", "HESSIANS"]

HESSIANS = ("auto", "exact", "finite-difference", "gauss-newton")
GLOBALIZATIONS = ("merit", "filter")


@dataclass(frozen=True)
class SQPOptions:
    r"""Settings of :func:`~quadrotor_lib.engine.solver.solve_sqp`.

    Every field is checked at construction; a bad value raises
    :class:`~quadrotor_lib.engine.solver.InvalidOptionError` (a :class:`ValueError`) naming it.

    Attributes
    ----------
    max_iterations : int
        Maximum number of SQP iterations (each solves one or more QPs).
    max_time : float or None
        Wall-time budget of one call in s. When it runs out the solver returns the last
        accepted iterate with status ``TIME_LIMIT`` (checked before each iteration, and
        passed on to Clarabel as its ``time_limit``). ``None``: no budget.
    tol_primal : float
        Tolerance on the primal infeasibility (inf-norm, unscaled).
    tol_stationarity : float
        Tolerance on the *scaled* stationarity and complementarity,
        :math:`\|\nabla_w L\|_\infty / s_d` and :math:`\|Z g\|_\infty / s_c` with IPOPT's
        scaling :math:`s_d = \max(s_{\max}, (\|\lambda\|_1 + \|z\|_1)/(m + n_b))/s_{\max}`,
        :math:`s_c = \max(s_{\max}, \|z\|_1 / n_b)/s_{\max}` (:math:`m` equality rows,
        :math:`n_b` bound rows), so large multipliers loosen the test in proportion.
    multiplier_scale : float
        :math:`s_{\max}` above (IPOPT's default 100); ``inf`` switches the scaling off.
    tol_step : float
        Converged also when a full step has inf-norm below this (and primal is met).
    tol_acceptable_primal, tol_acceptable_stationarity : float
        Looser "acceptable" tolerances (same measures). Status ``ACCEPTABLE`` when they
        hold at ``acceptable_iterations`` consecutive iterates, or where the line search
        stalls (instead of ``LINE_SEARCH_FAILED``). ``MAX_ITERATIONS`` and ``TIME_LIMIT``
        are reported as such (as IPOPT does), whatever the measures.
    acceptable_iterations : int
        Consecutive acceptable iterates needed (IPOPT's ``acceptable_iter`` is 15).
    hessian : {"auto", "exact", "finite-difference", "gauss-newton"}
        Hessian of the QP. ``"exact"``: the Lagrangian Hessian from
        ``problem.dynamics_hessian``; ``"finite-difference"``: the same from forward
        differences of the user's Jacobians (see :mod:`quadrotor_lib.engine.solver.sqp.hessian`);
        ``"auto"``: exact when ``dynamics_hessian`` is given, else finite differences;
        ``"gauss-newton"``: the cost Hessian only.
    qp_solver : str or QPSolver
        The QP method: a name of :func:`~quadrotor_lib.engine.solver.qp.make_qp_solver` (``"default"``: the
        active-set method, then the interior-point method, then Clarabel; ``"active-set"``,
        ``"interior-point"``, or any installed qpsolvers backend alone, e.g. ``"clarabel"``, ``"piqp"``,
        ``"osqp"``, ``"proxqp"``), built with its default settings for each solve; or a
        :class:`~quadrotor_lib.engine.solver.qp.QPSolver` (``make_qp_solver(name, **settings)``, or the
        user's own), which then solves every QP.
    line_search : bool
        Backtracking line search (see ``globalization``); ``False`` takes full steps (real-time iteration).
    armijo, backtracking, min_step_length : float
        Sufficient-decrease constant, step shrink factor, smallest step tried.
    penalty_margin : float
        Merit penalty is kept at least ``penalty_margin`` times the largest multiplier.
    final_kkt_measures : bool
        Evaluate the KKT measures at the returned iterate when the solve stops at
        ``max_iterations`` (Jacobians, gradient, multiplier residuals). ``False`` skips that
        evaluation, as acados' RTI does by default: the result's stationarity, complementarity and
        KKT residual are then NaN, its primal infeasibility is that of the returned iterate, and its
        status stays ``MAX_ITERATIONS``. The MPC's ``mode="rti"`` sets it to ``False``; the control
        does not depend on it.
    curvature_threshold : float
        A step of a Lagrangian Hessian whose blocks are positive semidefinite needs
        :math:`d^\top H d \ge` this times :math:`\|d\|^2`, and so does a backend step of indefinite
        blocks; an active-set step of indefinite blocks must pass the inertia test on its active set
        instead (see :mod:`~quadrotor_lib.engine.solver.sqp.hessian_policy`).
    inertia_delta_init, inertia_delta_growth, inertia_delta_max : float
        Inertia correction of a Lagrangian Hessian whose reduced Hessian is indefinite
        (see :mod:`~.hessian_policy` and :mod:`~quadrotor_lib.engine.solver.qp.convexification`):
        :math:`H + \delta I` with :math:`\delta` starting at ``inertia_delta_init`` (or a third of
        the last successful :math:`\delta`) and multiplied by ``inertia_delta_growth`` until the
        inertia test passes (IPOPT's :math:`\bar\delta_w^0 = 10^{-4}`, :math:`\kappa_w^+ = 8`);
        above ``inertia_delta_max`` the iteration uses a convex fallback, Gauss-Newton or (after a full
        step) Gauss-Newton plus the positive part of the dynamics' curvature (a large :math:`\delta`
        passes the test but damps the steps).
    damping_init : float
        First Levenberg-Marquardt damping of a Lagrangian Hessian after a short step (see
        :mod:`~quadrotor_lib.engine.solver.sqp.hessian_policy`); 0 turns the damping off.
    globalization : {"filter", "merit"}
        Line search acceptance (:mod:`~quadrotor_lib.engine.solver.sqp.globalization`): IPOPT's filter, with the
        L1 merit function as a fall-back (default), or the L1 merit function alone.
    verbose : bool
        Print one line per iteration.
    """

    max_iterations: int = 100
    max_time: float | None = None
    tol_primal: float = 1e-8
    tol_stationarity: float = 1e-6
    multiplier_scale: float = 100.0
    tol_step: float = 1e-9
    tol_acceptable_primal: float = 1e-6
    tol_acceptable_stationarity: float = 1e-5
    acceptable_iterations: int = 15
    hessian: str = "auto"
    qp_solver: str | QPSolver = "default"
    line_search: bool = True
    globalization: str = "filter"
    armijo: float = 1e-4
    backtracking: float = 0.5
    min_step_length: float = 1e-8
    penalty_margin: float = 2.0
    final_kkt_measures: bool = True
    curvature_threshold: float = 1e-8
    inertia_delta_init: float = 1e-4
    inertia_delta_growth: float = 8.0
    inertia_delta_max: float = 1e-2
    damping_init: float = 1e-1
    verbose: bool = False

    def __post_init__(self) -> None:
        _check_choice("hessian", self.hessian, HESSIANS)
        _check_choice("globalization", self.globalization, GLOBALIZATIONS)
        for name in ("max_iterations", "acceptable_iterations"):
            _check_int(name, getattr(self, name), minimum=1)
        for name in ("line_search", "verbose", "final_kkt_measures"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise InvalidOptionError(f"{name} must be True or False, got {getattr(self, name)!r}")
        positive = (
            "tol_primal", "tol_stationarity", "tol_step", "min_step_length", "multiplier_scale",
            "tol_acceptable_primal", "tol_acceptable_stationarity", "inertia_delta_init", "inertia_delta_max",
        )
        for name in positive:
            _check_real(name, getattr(self, name), lower=0.0, allow_inf=name == "multiplier_scale")
        _check_real("damping_init", self.damping_init, lower=0.0, closed=True)
        _check_real("backtracking", self.backtracking, lower=0.0, upper=1.0)
        _check_real("armijo", self.armijo, lower=0.0, upper=1.0)
        _check_real("penalty_margin", self.penalty_margin, lower=1.0, closed=True)
        _check_real("curvature_threshold", self.curvature_threshold, lower=0.0, closed=True)
        _check_real("inertia_delta_growth", self.inertia_delta_growth, lower=1.0)
        if self.max_time is not None:
            _check_real("max_time", self.max_time, lower=0.0)
        if not isinstance(self.qp_solver, QPSolver) and self.qp_solver not in qp_method_names():
            raise InvalidOptionError(f"qp_solver {self.qp_solver!r} is neither a QPSolver nor a QP method's name; "
                                     f"available: {qp_method_names()}")


def _check_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise InvalidOptionError(f"{name} must be one of {choices}, got {value!r}")


def _check_int(name: str, value: object, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise InvalidOptionError(f"{name} must be an integer >= {minimum}, got {value!r}")


def _check_real(
    name: str, value: object, lower: float, upper: float = np.inf, closed: bool = False, allow_inf: bool = False
) -> None:
    """Check ``lower < value < upper`` (``lower <= value`` when ``closed``) for a real number."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidOptionError(f"{name} must be a real number, got {value!r}")
    ok = (value >= lower if closed else value > lower) and value < upper or (allow_inf and value == np.inf)
    if not ok or (np.isinf(value) and not allow_inf):
        interval = f"{'[' if closed else '('}{lower:g}, {upper:g})"
        raise InvalidOptionError(f"{name} must be in {interval}, got {value!r}")
