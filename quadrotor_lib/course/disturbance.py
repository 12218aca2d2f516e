r"""The disturbance model: bounded velocity pushes on a schedule.

The course simulator adds, right after the Euler step of step :math:`i`, a push
:math:`w_i` to the velocities of the new state,

.. math::

    z_{i+1} = F(z_i, u_i) + E\,w_i,\qquad
    E = [e_{v_x}\; e_{v_y}\; e_\omega],\qquad
    w_i \sim \mathcal U([-\bar w, \bar w]) \text{ if } i \in \mathcal S,\ w_i = 0 \text{ otherwise},

with the bound :math:`\bar w = (1, 1, 1)` (m/s, m/s, rad/s) and the schedule
:math:`\mathcal S = \{0, 25, 50, \dots\}` (every second at :math:`\Delta t = 0.04` s). A
:class:`PushModel` holds :math:`\bar w` and :math:`\mathcal S`: the simulator draws the
pushes from it and the MPC derives its constraint tightening from it, so both read the
same numbers. With ``known_instants=False`` the controller assumes only what the model bounds (at most one push
in any window of ``period`` steps), not when they come: :meth:`PushModel.may_push` is then true at every step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..engine.checks import check_nonnegative_int, check_positive_int, check_real, check_vector
from .model import QuadrotorParams, check_params

__all__ = ["ForcedPushRng", "PushModel", "PUSHED_STATES"]

PUSHED_STATES = (1, 3, 5)  # v_x, v_y, omega


@dataclass(frozen=True)
class PushModel:
    """Bounded pushes :math:`|w_j| \\le \\bar w_j` on :math:`(v_x, v_y, \\omega)`, added after the Euler step.

    Attributes
    ----------
    bound : tuple of 3 floats
        :math:`\\bar w` for :math:`v_x` (m/s), :math:`v_y` (m/s) and :math:`\\omega` (rad/s).
        Zero everywhere means no push.
    period : int or None
        Steps between pushes (25 = every second for the course). ``None``: a push may come
        at *any* step, as often as every step (no guarantee of the robust Bonus covers that).
    first_step : int
        Step :math:`i` of the first push (it is added to :math:`z_{i+1}`): the schedule's phase.
    known_instants : bool
        Whether the controller may use the schedule (``True``, the course's). ``False``: at most one push
        per ``period`` steps, at instants the controller does not know (:meth:`may_push`); the simulator
        still draws them on the schedule (:meth:`is_push_step`).
    """

    bound: tuple[float, float, float] = (1.0, 1.0, 1.0)
    period: int | None = 25
    first_step: int = 0
    known_instants: bool = True

    def __post_init__(self) -> None:
        bound = check_vector(self.bound, "PushModel.bound", len(PUSHED_STATES), minimum=0.0)
        object.__setattr__(self, "bound", tuple(float(b) for b in bound))
        if self.period is not None:
            object.__setattr__(self, "period", check_positive_int(self.period, "PushModel.period"))
        object.__setattr__(self, "first_step", check_nonnegative_int(self.first_step, "PushModel.first_step"))
        if not isinstance(self.known_instants, bool | np.bool_):
            raise TypeError(f"PushModel.known_instants must be True or False, got {self.known_instants!r}")
        object.__setattr__(self, "known_instants", bool(self.known_instants))

    @classmethod
    def course(cls, params: QuadrotorParams | None = None, scale: float = 1.0, *,
               known_instants: bool = True) -> PushModel:
        """The course's pushes: uniform in :math:`[-s, s]` on each component, every second from step 0
        (``known_instants=False``: the controller does not use the instants)."""
        p = check_params(params)
        s = check_real(scale, "push scale", minimum=0.0)
        return cls(bound=(s, s, s), period=p.steps_per_second, first_step=0, known_instants=known_instants)

    def scaled(self, scale: float) -> PushModel:
        """The same schedule with the bound multiplied by ``scale``."""
        s = check_real(scale, "push scale", minimum=0.0)
        return PushModel(tuple(s * b for b in self.bound), self.period, self.first_step, self.known_instants)

    @property
    def bound_array(self) -> np.ndarray:
        """:math:`\\bar w` as an array of shape (3,)."""
        return np.asarray(self.bound, dtype=float)

    @property
    def is_zero(self) -> bool:
        """True when the bound is zero (no push)."""
        return not any(self.bound)

    def is_push_step(self, steps: np.ndarray | int) -> np.ndarray:
        """Whether a push is added after step ``i`` (array of bool, same shape as ``steps``).

        With an unknown schedule (``period=None``) every step from ``first_step`` on may carry one.
        """
        i = np.asarray(steps)
        after = i >= self.first_step
        if self.period is None:
            return after
        return after & ((i - self.first_step) % self.period == 0)

    def may_push(self, steps: np.ndarray | int) -> np.ndarray:
        """Whether the controller must expect a push after step ``i``: :meth:`is_push_step` when it knows the
        instants, every step otherwise."""
        return self.is_push_step(steps) if self.known_instants else np.ones(np.shape(steps), dtype=bool)

    def push_steps(self, horizon_length: int) -> np.ndarray:
        """Indices :math:`i < T` of the steps after which a push is added."""
        T = check_positive_int(horizon_length, "horizon_length")
        return np.flatnonzero(self.is_push_step(np.arange(T)))

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One push :math:`w \\sim \\mathcal U([-\\bar w, \\bar w])`, shape (3,)."""
        b = self.bound_array
        return rng.uniform(-b, b)


class ForcedPushRng:
    """Draws as ``numpy.random.default_rng(seed)`` does, except that draw ``index`` is ``scale * high``."""

    def __init__(self, seed: int, index: int, scale: Sequence[float]) -> None:
        self.rng, self.index, self.scale, self.draws = np.random.default_rng(seed), int(index), np.asarray(scale), 0

    def uniform(self, low, high):
        w = self.rng.uniform(low, high)
        if self.draws == self.index:
            w = self.scale * np.asarray(high, dtype=float)
        self.draws += 1
        return w
