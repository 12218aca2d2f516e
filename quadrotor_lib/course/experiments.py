r"""Experiments of the notebooks: the looping design's ablation, the RTI feedback gains along a flight, the
recovery mode under hard pushes, thrust chatter, and where the altitude bound of a plan is active.

Each function flies or reads what the notebooks show and returns a small record; the notebooks print and
plot it, and :mod:`quadrotor_lib.report` turns the same records into the report's numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ..engine.solver import SQPResult
from .analysis import riccati_gains, rti_linearization
from .disturbance import PushModel
from .looping import LoopingDesign, looping_problem, solve_looping
from .metrics import loop_metrics
from .model import QuadrotorParams
from .mpc import MPCController
from .simulator import Flight, fly

__all__ = ["AblationRow", "BoundActivity", "GainRecord", "RecoveryComparison", "bound_activity", "design_ablation",
           "design_variants", "record_gains", "recovery_comparison", "thrust_jumps"]


def design_variants(design: LoopingDesign) -> dict[str, LoopingDesign]:
    """``design`` and its variants with one weight changed (the ablation of the report), by label."""
    return {
        "nominal design": design,
        "$q_\\theta = 0$": replace(design, q_angle=0.0),
        "$q_v = 0$": replace(design, q_velocity=0.0),
        "$q_\\omega = 0$": replace(design, q_rate=0.0),
        "$Q_N = 0$": replace(design, q_terminal=0.0),
        "$R \\times 10$": replace(design, r_thrust=10 * design.r_thrust),
        "$R / 10$": replace(design, r_thrust=design.r_thrust / 10),
        "$q_p / 10$": replace(design, q_position=design.q_position / 10),
    }


class AblationRow(NamedTuple):
    """One variant's optimum: iterations, rotation (rad), largest position and angle errors to its reference,
    final position error (m), thrust range (N), lowest altitude (m) and the solver's status."""

    variant: str
    iterations: int
    rotation: float
    max_error: float
    angle_error: float
    final_error: float
    u_min: float
    u_max: float
    min_altitude: float
    status: str


def design_ablation(params: QuadrotorParams, variants: dict[str, LoopingDesign], horizon: int = 250) -> list:
    """Each variant solved from its own initial guess: one :class:`AblationRow` each."""
    rows = []
    for name, d in variants.items():
        r = solve_looping(params, horizon=horizon, design=d)
        x_ref = looping_problem(params, horizon=horizon, design=d).x_ref
        mv = loop_metrics(r.states, x_ref)
        rows.append(AblationRow(name, r.iterations, mv.rotation, mv.max_tracking_error,
                                np.abs(r.states[:, 4] - x_ref[:, 4]).max(), mv.final_position_error,
                                r.controls.min(), r.controls.max(), mv.min_altitude, str(r.status)))
    return rows


@dataclass(frozen=True)
class GainRecord:
    """A flight and the RTI feedback gain :math:`K_0` (2, 6) at each of its steps (NaN before the first
    solution), with the steps where a thrust sits on a bound (where :math:`K_0` does not apply)."""

    flight: Flight
    gains: np.ndarray  # (T, 2, 6)
    saturated: np.ndarray  # (T,) bool

    @property
    def collective(self) -> np.ndarray:
        """Gains of the collective thrust :math:`u_1 + u_2`, (T, 6)."""
        return self.gains[:, 0] + self.gains[:, 1]

    @property
    def differential(self) -> np.ndarray:
        """Gains of the differential thrust :math:`u_1 - u_2`, (T, 6)."""
        return self.gains[:, 0] - self.gains[:, 1]


def record_gains(plan: SQPResult, params: QuadrotorParams, steps: int, *, pushes: PushModel,
                 seed: int) -> GainRecord:
    """Fly the RTI MPC of ``plan`` and record :math:`K_0` of :func:`~.analysis.riccati_gains` at every step, with
    the weights of the problem the controller solved there (tracking or recovery)."""
    mpc, gains = MPCController(plan, params), []

    def recording(z: np.ndarray, k: int) -> np.ndarray:
        point = rti_linearization(mpc, z, k) if mpc.last_result is not None else None
        u = mpc(z, k)
        solved = mpc.problem
        gains.append(np.full((2, 6), np.nan) if point is None else
                     riccati_gains(*point, solved.Q, solved.R, solved.Q_terminal, params)[0])
        return u

    flight = fly(np.zeros(6), recording, steps, pushes=pushes, seed=seed, params=params)
    saturated = np.any((flight.controls <= params.u_min + 1e-6) | (flight.controls >= params.u_max - 1e-6), axis=1)
    return GainRecord(flight, np.array(gains), saturated)


def thrust_jumps(controls: np.ndarray, params: QuadrotorParams) -> int:
    """Steps whose thrust changes by more than half the thrust range from the step before."""
    return int(np.sum(np.abs(np.diff(controls, axis=0)) > 0.5 * (params.u_max - params.u_min)))


@dataclass(frozen=True)
class RecoveryComparison:
    """The same hard pushes flown with the tracking weights only and with the recovery mode, and the steps the
    recovery mode was on."""

    seed: int
    scale: float
    tracking: Flight
    recovery: Flight
    recovering: np.ndarray  # (T,) bool

    @property
    def deepest(self) -> tuple[float, float]:
        """The lowest altitudes, tracking weights only and with the recovery mode (m)."""
        return float(self.tracking.states[:, 2].min()), float(self.recovery.states[:, 2].min())


def recovery_comparison(plan: SQPResult, params: QuadrotorParams, steps: int, *, seed: int,
                        scale: float) -> RecoveryComparison:
    """Course pushes scaled by ``scale``, one seed, with and without the recovery mode."""
    hard = PushModel.course(params, scale)
    with_mode = MPCController(plan, params)
    recovery = fly(np.zeros(6), with_mode, steps, pushes=hard, seed=seed, params=params)
    tracking = fly(np.zeros(6), MPCController(plan, params, recovery_mode=None), steps, pushes=hard, seed=seed,
                   params=params)
    return RecoveryComparison(seed, scale, tracking, recovery, np.array(with_mode.stats.recovering))


@dataclass(frozen=True)
class BoundActivity:
    """Knots where a plan's altitude bound is active (multiplier below -1e-8), how many lie inside the loop
    phase, and the largest multiplier at the knots the controls reach (k >= 2): what a soft bound's price must
    exceed."""

    knots: np.ndarray
    in_loop: np.ndarray  # bool, one per knot of ``knots``
    max_multiplier: float


def bound_activity(plan: SQPResult, params: QuadrotorParams, design: LoopingDesign) -> BoundActivity:
    """The :class:`BoundActivity` of the altitude bound of ``plan``."""
    knots = np.flatnonzero(plan.state_bound_multipliers[:, 2] < -1e-8)
    t = knots * params.dt
    in_loop = (t >= design.t_start) & (t <= design.t_start + design.duration)
    return BoundActivity(knots, in_loop, float(np.abs(plan.state_bound_multipliers[2:, 2]).max()))
