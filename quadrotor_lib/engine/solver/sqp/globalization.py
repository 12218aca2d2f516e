r"""Globalization of the SQP step: backtracking with the filter (the default) or the L1 merit function.

:func:`backtrack` tries :math:`\alpha = 1, \beta, \beta^2, \dots` with each acceptance test in
turn: the filter's, then (when the filter finds no acceptable step) the merit function's.

**Filter** (Wächter & Biegler, 2006; IPOPT's globalization). A trial point :math:`w + \alpha d`
is judged by two numbers, the constraint violation
:math:`\theta(w) = \|c(w)\|_1 + \|\text{hard bound violation}\|_1` and the objective
:math:`f(w) = J(w)` (soft-bound penalties included), instead of one weighted sum: no
penalty parameter has to be chosen, so large multipliers (a heavy terminal weight, a long
horizon) do not shorten the steps that reduce the objective while the dynamics defects
grow a little. With the constants of the paper,

* the trial is **rejected** if it is not finite, if :math:`\theta > \theta_{\max}`
  (:math:`\theta_{\max} = 10^2 \max(1, \theta_0)`, two orders below IPOPT's: an SQP step has no
  fraction-to-the-boundary damping, and a tighter envelope keeps a full step from leaving
  feasibility far behind on a guess far from the solution), or if the
  filter holds a pair :math:`(\theta_j, f_j)` of an earlier iterate with
  :math:`\theta \ge (1-\gamma_\theta)\theta_j` and :math:`f \ge f_j - \gamma_f \theta_j` (the pairs are
  stored with these margins, as IPOPT does);
* an **f-type** step: when the QP step predicts an objective decrease that dominates the
  violation (the *switching condition* :math:`m < 0`,
  :math:`\alpha(-m)^{s_f} > \delta\,\theta^{s_\theta}`, with the predicted decrease
  :math:`m = \nabla f^\top d`) and :math:`\theta \le \theta_{\min}`, the trial needs the Armijo
  decrease :math:`f_+ \le f + \eta\,\alpha\,m`;
* otherwise an **h-type** step needs :math:`\theta_+ \le (1-\gamma_\theta)\theta` or
  :math:`f_+ \le f - \gamma_f\theta`, and the current pair joins the filter once the step is
  taken.

IPOPT's feasibility restoration phase is not implemented: when the step length falls below
``min_step_length``, the merit line search takes over for that iteration and a new filter is started.

**L1 merit** (``SQPOptions(globalization="merit")``):
:math:`\phi_\mu(w) = J(w) + \mu\,\theta(w)` with the Armijo test
:math:`\phi_\mu(w + \alpha d) \le \phi_\mu(w) + \eta\,\alpha\,D\phi_\mu(w; d)`; the penalty is
set from the QP multipliers, :math:`\mu \ge \text{margin}\cdot\|(\lambda, z)\|_\infty` (soft rows
excluded), raised at once when too small and relaxed halfway towards that value when larger.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .linearization import Point

__all__ = ["THETA_MAX", "THETA_MIN", "Filter", "LineSearch", "backtrack"]

_GAMMA_THETA, _GAMMA_F = 1e-5, 1e-5
_S_THETA, _S_F, _DELTA = 1.1, 2.3, 1.0
_ETA = 1e-4
THETA_MIN, THETA_MAX = 1e-4, 1e2  # the filter's bounds on the violation, times max(1, theta_0)


@dataclass
class Filter:
    """The filter of one SQP solve: its pairs and the bounds :math:`\\theta_{\\min}, \\theta_{\\max}`."""

    theta_min: float
    theta_max: float
    pairs: list[tuple[float, float]] = field(default_factory=list)

    @classmethod
    def start(cls, theta0: float) -> Filter:
        """A new, empty filter for a solve whose first violation is ``theta0`` (module docstring)."""
        scale = max(1.0, theta0)
        return cls(THETA_MIN * scale, THETA_MAX * scale)

    def f_type(self, theta: float, slope: float, alpha: float) -> bool:
        """True when the step of length ``alpha`` is an objective (f-type) step."""
        return theta <= self.theta_min and slope < 0.0 and alpha * (-slope) ** _S_F > _DELTA * theta**_S_THETA

    def acceptable(self, theta: float, f: float, slope: float, alpha: float, theta_t: float, f_t: float) -> bool:
        """True when the trial pair ``(theta_t, f_t)`` at step ``alpha`` is accepted (module docstring)."""
        if not (np.isfinite(theta_t) and np.isfinite(f_t) and theta_t <= self.theta_max):
            return False
        for theta_j, f_j in self.pairs:  # stored with their margins
            if theta_t >= theta_j and f_t >= f_j:
                return False
        tol = 1e-12 * max(1.0, abs(f))
        if self.f_type(theta, slope, alpha):
            return f_t <= f + _ETA * alpha * slope + tol
        return theta_t <= (1.0 - _GAMMA_THETA) * theta or f_t <= f - _GAMMA_F * theta + tol

    def taken(self, theta: float, f: float, slope: float, alpha: float) -> None:
        """Record a step taken from ``(theta, f)``: an h-type step adds the pair, with its margins
        :math:`((1-\\gamma_\\theta)\\theta, f - \\gamma_f\\theta)`, to the filter (and drops the pairs it dominates)."""
        if not self.f_type(theta, slope, alpha):
            pair = ((1.0 - _GAMMA_THETA) * theta, f - _GAMMA_F * theta)
            self.pairs = [(t, g) for t, g in self.pairs if not (t >= pair[0] and g >= pair[1])]
            self.pairs.append(pair)


class LineSearch:
    """The globalization of one SQP solve: the filter and the merit penalty, kept from one iteration to the next.

    :meth:`search` backtracks along a step from a :class:`~quadrotor_lib.engine.solver.sqp.linearization.Point` with
    the filter's test, then the merit function's (``globalization="filter"``), or the merit function's
    alone; ``evaluate(w)`` gives the trial point at ``w``.
    """

    def __init__(self, opts, point: Point) -> None:
        self.opts, self.penalty, self.filter = opts, 0.0, Filter.start(point.theta)

    def raise_penalty(self, multipliers_max: float) -> None:
        r""":math:`\mu \ge` ``penalty_margin`` times the largest multiplier, relaxed halfway when larger."""
        need = self.opts.penalty_margin * multipliers_max
        self.penalty = need if self.penalty < need else max(need, 0.5 * (self.penalty + need))

    def search(self, point: Point, d: np.ndarray, slope_f: float, relaxation: float,
               evaluate: Callable[[np.ndarray], Point]) -> tuple[float, Point, float]:
        """``(alpha, trial point, merit at the start)``: the step length taken along ``d`` (below
        ``min_step_length``: none acceptable), with the objective's directional derivative ``slope_f`` and
        the share ``relaxation`` of the defects the step removes."""
        opts, theta, obj = self.opts, point.theta, point.cost
        phi0 = point.merit(self.penalty)
        slope = slope_f - self.penalty * relaxation * theta  # a relaxed step removes the share tau of the defects
        phi_tol = 1e-12 * max(1.0, abs(phi0))

        def merit_test(alpha: float, trial: Point) -> bool:
            phi_new = trial.merit(self.penalty)
            return np.isfinite(phi_new) and phi_new <= phi0 + opts.armijo * alpha * min(slope, 0.0) + phi_tol

        def filter_test(alpha: float, trial: Point) -> bool:
            return self.filter.acceptable(theta, obj, slope_f, alpha, trial.theta, trial.cost)

        tests = [filter_test, merit_test] if opts.globalization == "filter" else [merit_test]
        alpha, used, trial = backtrack(evaluate, point.w, d, tests, enabled=opts.line_search,
                                       backtracking=opts.backtracking, min_step_length=opts.min_step_length)
        if alpha >= opts.min_step_length and opts.line_search:
            if tests[used] is filter_test:
                self.filter.taken(theta, obj, slope_f, alpha)
            else:
                self.filter = Filter.start(theta)  # the merit step may not be acceptable to the old filter
        return alpha, trial, phi0


def backtrack(evaluate: Callable, w: np.ndarray, d: np.ndarray, tests: list[Callable], *, enabled: bool,
              backtracking: float, min_step_length: float) -> tuple[float, int, Point]:
    """Backtracking from :math:`\\alpha = 1` with each of ``tests`` in turn.

    ``evaluate(w)`` returns the trial point the tests read, ``test(alpha, trial)`` says whether it is
    accepted. Returns the step length, the index of the test that accepted it (the last one when
    none did: the length is then below ``min_step_length``) and the trial at that length. With
    ``enabled`` False the full step is taken.
    """
    for index, test in enumerate(tests):
        alpha = 1.0
        while True:
            trial = evaluate(w + alpha * d)
            if not enabled or test(alpha, trial):
                return alpha, index, trial
            alpha *= backtracking
            if alpha < min_step_length:
                break
    return alpha, len(tests) - 1, trial
