"""The plan a controller tracks: :class:`Plan`, states and controls on a time grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
    """

    states: np.ndarray
    controls: np.ndarray
    dt: float

    @classmethod
    def of(cls, plan: Plan | SQPResult | tuple, params: QuadrotorParams | None = None) -> Plan:
        """A checked copy of ``plan``: a :class:`Plan`, an :class:`SQPResult` or a pair ``(states, controls)``
        (the last two sampled every ``params.dt``)."""
        if isinstance(plan, Plan):
            return cls(np.array(plan.states), np.array(plan.controls), plan.dt)
        if isinstance(plan, SQPResult):
            states, controls = plan.states, plan.controls
        elif isinstance(plan, tuple | list) and len(plan) == 2:
            states, controls = (np.asarray(a, dtype=float) for a in plan)
        else:
            raise TypeError("plan must be a Plan, an SQPResult or a pair (states, controls), "
                            f"got {type(plan).__name__}")
        if states.ndim != 2 or states.shape[1] != NX or controls.shape != (len(states) - 1, NU):
            raise ValueError(f"plan must be (states (T+1, {NX}), controls (T, {NU})), "
                             f"got {states.shape}, {controls.shape}")
        if not (np.all(np.isfinite(states)) and np.all(np.isfinite(controls))):
            raise ValueError("plan states and controls must be finite (no NaN or inf)")
        return cls(np.array(states), np.array(controls), check_params(params).dt)
