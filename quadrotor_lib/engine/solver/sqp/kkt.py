r"""KKT measures of an iterate and the scaled convergence test.

At :math:`(w, \lambda, z)`, with :math:`c(w)` the equality residuals (initial condition
and dynamics defects), :math:`g(w) \ge 0` the bound gaps and :math:`z \ge 0` their
multipliers:

.. math::

    \text{primal} = \max\big(\|c(w)\|_\infty,\ \|\max(0, -g_{\text{hard}})\|_\infty\big),\quad
    \text{stationarity} = \|\nabla J + \nabla c\,\lambda + \nabla g\, z\|_\infty,\quad
    \text{complementarity} = \|z \circ g\|_\infty

(a soft row adds :math:`(\rho - z_r)\max(0, -g_r)` for its slack). As in IPOPT
(Wächter & Biegler 2006, eq. 5), stationarity and complementarity are compared with the
tolerance after division by

.. math::

    s_d = \frac{\max\big(s_{\max},\ (\|\lambda\|_1 + \|z\|_1)/(m + n_b)\big)}{s_{\max}},\qquad
    s_c = \frac{\max\big(s_{\max},\ \|z\|_1 / n_b\big)}{s_{\max}},

with :math:`m` equality rows, :math:`n_b` bound rows and :math:`s_{\max}` =
``multiplier_scale`` (100): with multipliers of average size below :math:`s_{\max}` the
test is the absolute one; with larger multipliers (a heavy terminal weight, noisy
derivatives) it is relative to them, since the rounding in :math:`\nabla c\,\lambda`
grows with :math:`\|\lambda\|`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .options import SQPOptions

__all__ = ["KKTMeasures", "kkt_measures"]


@dataclass(frozen=True)
class KKTMeasures:
    """Unscaled measures and the scalings :math:`s_d, s_c` (module docstring)."""

    primal: float
    stationarity: float
    complementarity: float
    dual_scale: float
    complementarity_scale: float

    @property
    def residual(self) -> float:
        """The largest unscaled measure."""
        return max(self.primal, self.stationarity, self.complementarity)

    def meets(self, tol_primal: float, tol_dual: float) -> bool:
        """Primal :math:`\\le` ``tol_primal`` and scaled stationarity, complementarity :math:`\\le` ``tol_dual``."""
        return (
            self.primal <= tol_primal
            and self.stationarity <= tol_dual * self.dual_scale
            and self.complementarity <= tol_dual * self.complementarity_scale
        )

    def converged(self, opts: SQPOptions) -> bool:
        """The convergence test of :class:`~quadrotor_lib.engine.solver.SQPOptions`."""
        return self.meets(opts.tol_primal, opts.tol_stationarity)

    def acceptable(self, opts: SQPOptions) -> bool:
        """The looser "acceptable" test."""
        return self.meets(opts.tol_acceptable_primal, opts.tol_acceptable_stationarity)


def kkt_measures(
    defects: np.ndarray,
    hard_violation: np.ndarray,
    dual_residual: np.ndarray,
    lam: np.ndarray,
    z: np.ndarray,
    *,
    gaps: np.ndarray,
    soft: np.ndarray,
    rho_soft: float,
    s_max: float,
) -> KKTMeasures:
    """KKT measures at an iterate.

    Parameters
    ----------
    defects : ndarray
        Equality residuals :math:`c(w)`.
    hard_violation : ndarray
        Violation of the hard bound rows.
    dual_residual : ndarray
        :math:`\\nabla J + \\nabla c\\,\\lambda + \\nabla g\\, z`.
    lam, z : ndarray
        Equality and bound multipliers.
    gaps, soft : ndarray
        Gap and soft flag of every bound row.
    rho_soft : float
        L1 weight of the soft rows (0 when none).
    s_max : float
        ``multiplier_scale``.
    """
    primal = max(float(np.abs(defects).max()), float(hard_violation.max(initial=0.0)))
    stationarity = float(np.abs(dual_residual).max())
    comp = z * np.maximum(gaps, 0.0)
    if rho_soft:
        comp = np.where(soft, comp + (rho_soft - z) * np.maximum(-gaps, 0.0), comp)
    complementarity = float(np.abs(comp).max(initial=0.0))
    z_l1, n_b = float(np.abs(z).sum()), z.size
    if np.isfinite(s_max):
        s_d = max(s_max, (float(np.abs(lam).sum()) + z_l1) / (lam.size + n_b)) / s_max
        s_c = max(s_max, z_l1 / n_b) / s_max if n_b else 1.0
    else:
        s_d = s_c = 1.0
    return KKTMeasures(primal, stationarity, complementarity, s_d, s_c)
