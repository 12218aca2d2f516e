r"""Figures of merit of a planned or flown looping, and the one definition of "completed".

A looping is **completed** when the body has turned through at least
:math:`2\pi - \epsilon_\theta` (``ROTATION_TOL``) and, from that instant on, the path comes
back within ``CLOSURE_TOL`` of its start: a full rotation, then back to the start. Where the
vehicle is at the *end* of the record is a separate figure: the flight is **settled** when its
final position is within ``CLOSURE_TOL`` of the start and its final attitude within
``ROTATION_TOL`` of one turn. The two differ under pushes: the course pushes every second, so
the last push (at 9 s of a 10 s flight) leaves less than a second to recover, and a large push
there can leave a completed loop unsettled. The body angle is *unwrapped* first
(consecutive samples differ by less than :math:`\pi`, true for any flight at
:math:`\Delta t = 0.04` s below 78 rad/s), so a record of the angle wrapped to
:math:`(-\pi, \pi]`, as an attitude estimator reports it, gives the same metrics as the
raw angle.

Arrays are time-major: states ``(T+1, 6)``. The course simulator's ``(6, T+1)`` layout
is converted once, by :meth:`~quadrotor_lib.course.simulator.Flight.from_course`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import NX, PX, PY, THETA, VY

__all__ = ["CLOSURE_TOL", "ROTATION_TOL", "LoopMetrics", "PushExcursion", "loop_metrics", "push_excursion",
           "unwrap_angle"]

CLOSURE_TOL = 0.3  # m: the path must come back this close to its start
ROTATION_TOL = 0.3  # rad: the body must turn through at least 2 pi minus this


def unwrap_angle(states: np.ndarray) -> np.ndarray:
    """Copy of ``states`` (T+1, 6) with the body angle unwrapped, starting on the branch of ``states[0]``."""
    X = np.array(states, dtype=float)
    X[:, THETA] = np.unwrap(X[:, THETA])
    return X


@dataclass(frozen=True)
class LoopMetrics:
    """Figures of merit of a flown or planned looping (lengths in m, angles in rad).

    Attributes
    ----------
    rotation : float
        Final minus initial body angle (unwrapped; :math:`2\\pi` for one loop).
    max_rotation : float
        Largest body angle minus the initial one over the record.
    final_attitude_error : float
        :math:`|\\text{rotation} - 2\\pi|`.
    closure_error : float
        Smallest distance to the initial position once the body has turned through
        :math:`2\\pi` - ``rotation_tol`` (inf if it never turns that far).
    final_position_error : float
        Distance between the final and the initial position.
    closes : bool
        ``closure_error <= closure_tol``.
    min_altitude : float
        Smallest :math:`p_y`.
    max_tracking_error : float
        Largest position distance to the reference (NaN without reference).
    rms_tracking_error : float
        Root mean square of that distance (NaN without reference).
    completed : bool
        ``max_rotation >= 2 pi - rotation_tol`` and ``closes``.
    settled : bool
        ``final_position_error <= closure_tol`` and ``final_attitude_error <= rotation_tol``.
    """

    rotation: float
    max_rotation: float
    final_attitude_error: float
    closure_error: float
    final_position_error: float
    closes: bool
    min_altitude: float
    max_tracking_error: float
    rms_tracking_error: float
    completed: bool
    settled: bool


def _time_major(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != NX or len(arr) == 0:
        raise ValueError(
            f"{name} must have shape (T+1, {NX}) (time-major; convert the simulator's (6, T+1) output "
            f"with Flight.from_course or .T), got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def loop_metrics(
    states: np.ndarray,
    reference: np.ndarray | None = None,
    closure_tol: float = CLOSURE_TOL,
    rotation_tol: float = ROTATION_TOL,
) -> LoopMetrics:
    """Metrics of a trajectory ``states`` of shape (T+1, 6).

    ``reference`` (same layout, e.g. the plan) gives the position tracking errors,
    compared over the common length.
    """
    X = unwrap_angle(_time_major("states", states))
    turned = X[:, THETA] - X[0, THETA]
    rotation = float(turned[-1])
    dist = np.hypot(X[:, PX] - X[0, PX], X[:, PY] - X[0, PY])
    after = np.flatnonzero(turned >= 2 * np.pi - rotation_tol)
    closure = float(dist[after[0] :].min()) if after.size else float("inf")
    max_err = rms_err = float("nan")
    if reference is not None:
        ref = _time_major("reference", reference)
        n = min(len(ref), len(X))
        err = np.hypot(X[:n, PX] - ref[:n, PX], X[:n, PY] - ref[:n, PY])
        max_err, rms_err = float(err.max()), float(np.sqrt(np.mean(err**2)))
    closes = closure <= closure_tol
    attitude_error = abs(rotation - 2 * np.pi)
    return LoopMetrics(
        rotation=rotation,
        max_rotation=float(turned.max()),
        final_attitude_error=attitude_error,
        closure_error=closure,
        final_position_error=float(dist[-1]),
        closes=closes,
        min_altitude=float(X[:, PY].min()),
        max_tracking_error=max_err,
        rms_tracking_error=rms_err,
        completed=bool(closes),
        settled=bool(dist[-1] <= closure_tol and attitude_error <= rotation_tol),
    )


@dataclass(frozen=True)
class PushExcursion:
    r"""The deepest point of a disturbed flight and the last push before it (lengths in m, times in s).

    ``deepest_below_start`` is the lowest altitude minus the start's, at ``deepest_time``;
    ``push_time``, ``push_vy`` and ``push_attitude`` describe the last push before it (its time, its
    :math:`\Delta v_y`, and the body angle right after it, in :math:`[0, 2\pi)`, :math:`\pi` upside
    down); ``drop`` is the altitude lost from right after that push to the lowest point, and
    ``least_drop`` the least any controller could lose from that state: upright at full thrust from
    the first step on, :math:`\Delta t \sum_l \max(0, -v_y^+ - l\,\Delta t\,(2u_{\max}/m - g))`
    (:func:`~quadrotor_lib.course.tightening.altitude_backoff` with the push bound :math:`-v_y^+`), the
    physically unavoidable part. The push figures are NaN when no push came before the lowest point.
    ``lowest_after_push`` is the lowest altitude over the ``window`` steps in which each push acts
    before a controller can have answered it (from two steps after the push: a push moves the velocities
    of the next state, and the altitude one step later): where a push uses up an altitude margin; NaN
    without pushes.
    """

    deepest_below_start: float
    deepest_time: float
    push_time: float
    push_vy: float
    push_attitude: float
    drop: float
    least_drop: float
    lowest_after_push: float = float("nan")


def push_excursion(flight, params, window: int = 1) -> PushExcursion:
    """The :class:`PushExcursion` of a :class:`~quadrotor_lib.course.simulator.Flight` of the vehicle ``params``;
    ``window``: the steps after each push that :attr:`PushExcursion.lowest_after_push` covers."""
    from .disturbance import PushModel
    from .tightening import altitude_backoff

    z, steps = flight.states, len(flight.states) - 1
    deepest = int(np.argmin(z[:, PY]))
    before = flight.push_steps[flight.push_steps + 1 <= deepest]
    push_t = push_vy = push_theta = drop = least_drop = float("nan")
    if before.size:
        k = int(before[-1])
        push_t, push_vy = float(flight.t[k + 1]), float(flight.pushes[k, 1])
        push_theta = float(np.mod(z[k + 1, THETA], 2 * np.pi))
        drop = float(z[k + 1, PY] - z[deepest, PY])
        falling = PushModel(bound=(0.0, max(0.0, -float(z[k + 1, VY])), 0.0))
        try:
            least_drop = float(altitude_backoff(falling, params, steps)[-1])
        except ValueError:  # the thrust cannot lift this vehicle at all: it falls forever
            least_drop = float("inf")
    reached = [z[k + 2 : k + 2 + window, PY] for k in flight.push_steps if k + 2 < len(z)]
    lowest = float(np.concatenate(reached).min()) if reached else float("nan")
    return PushExcursion(float(z[deepest, PY] - z[0, PY]), float(flight.t[deepest]), push_t, push_vy, push_theta, drop,
                         least_drop, lowest)
