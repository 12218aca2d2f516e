"""The plan a controller tracks: :class:`Plan`, states and controls on a time grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine.checks import check_real
from ..engine.solver import SQPResult
from .model import NU, NX, QuadrotorParams, check_params

__all__ = ["Plan"]


@dataclass(frozen=True, eq=False)
class Plan:
    r"""A quadrotor trajectory :math:`(x_k)_{k=0}^{T}`, :math:`(u_k)_{k=0}^{T-1}` sampled every ``dt``.

    Attributes
    ----------
    states : ndarray, shape (T+1, 6)
    controls : ndarray, shape (T, 2)
    dt : float
        Sampling period in s.

    Constructed, it holds checked float copies: finite arrays of those shapes, ``dt > 0``.
    """

    states: np.ndarray
    controls: np.ndarray
    dt: float

    def __post_init__(self) -> None:
        states, controls = (np.array(a, dtype=float) for a in (self.states, self.controls))  # copies
        if states.ndim != 2 or states.shape[1] != NX or controls.shape != (len(states) - 1, NU):
            raise ValueError(f"plan must be (states (T+1, {NX}), controls (T, {NU})), "
                             f"got {states.shape}, {controls.shape}")
        if not (np.all(np.isfinite(states)) and np.all(np.isfinite(controls))):
            raise ValueError("plan states and controls must be finite (no NaN or inf)")
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "controls", controls)
        object.__setattr__(self, "dt", check_real(self.dt, "Plan.dt", minimum=0.0, strict=True))

    @classmethod
    def of(cls, plan: Plan | SQPResult | tuple, params: QuadrotorParams | None = None) -> Plan:
        """A checked copy of ``plan``: a :class:`Plan`, an :class:`SQPResult` or a pair ``(states, controls)``
        (the last two sampled every ``params.dt``)."""
        if isinstance(plan, Plan):
            return cls(plan.states, plan.controls, plan.dt)
        if isinstance(plan, SQPResult):
            return cls(plan.states, plan.controls, check_params(params).dt)
        if isinstance(plan, tuple | list) and len(plan) == 2:
            return cls(plan[0], plan[1], check_params(params).dt)
        raise TypeError("plan must be a Plan, an SQPResult or a pair (states, controls), "
                        f"got {type(plan).__name__}")
