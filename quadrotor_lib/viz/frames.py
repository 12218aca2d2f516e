r"""Which states an animation shows: real time while the quadrotor moves, faster while it hovers.

An animation of a 10 s run in which the looping takes 2.5 s would otherwise spend most
of its time on a still hover with only the clock moving. :func:`animation_frames`
keeps real-time playback (subsampled to a frame rate) and plays the hover phases
``hover_speedup`` times faster; the animation marks those frames.

A hover phase is a stretch of at least ``min_hover`` seconds in which the *reference*
(the plan the quadrotor follows) stands still, less ``guard`` seconds next to a
manoeuvre so the wind-up and the settling stay in real time. Without a reference the
trajectory itself must stand still. Standing still means a speed below
``still_speed`` (m/s) and a body rate below ``still_rate`` (rad/s), both from finite
differences of the pose.
"""

from __future__ import annotations

import math

import numpy as np

from ..course.model import NX, PX, PY, THETA

__all__ = ["hover_mask", "animation_frames"]


def hover_mask(
    track: np.ndarray,
    dt: float,
    *,
    still_speed: float = 0.05,
    still_rate: float = 0.05,
    min_hover: float = 1.0,
    guard: float = 0.5,
) -> np.ndarray:
    """Mark the instants of a trajectory that belong to a hover phase.

    Parameters
    ----------
    track : ndarray, shape (T+1, 6) or (T+1, 2)
        States or positions, time-major, one row every ``dt``.
    dt : float
        Time between rows in s.
    still_speed : float
        Largest speed in m/s that counts as still.
    still_rate : float
        Largest body rate in rad/s that counts as still (ignored for positions).
    min_hover : float
        Shortest hover phase in s (after the guards are removed).
    guard : float
        Time in s cut from each end of a still stretch that touches a motion.

    Returns
    -------
    ndarray of bool, shape (T+1,)
    """
    track = np.asarray(track, dtype=float)
    n = len(track)
    pose = track[:, [PX, PY, THETA]] if track.shape[1] == NX else track[:, :2]
    if n < 2:
        return np.zeros(n, dtype=bool)
    rate = np.abs(np.diff(pose, axis=0)) / dt
    still_step = np.hypot(rate[:, 0], rate[:, 1]) < still_speed
    if pose.shape[1] == 3:
        still_step &= rate[:, 2] < still_rate
    still = np.zeros(n, dtype=bool)  # an instant is still when the steps on both sides are
    still[0], still[-1] = still_step[0], still_step[-1]
    still[1:-1] = still_step[:-1] & still_step[1:]
    mask = np.zeros(n, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(int), [0]])))
    g = int(round(guard / dt))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):  # still over [start, stop)
        lo = start + (g if start > 0 else 0)
        hi = stop - (g if stop < n else 0)
        if (hi - lo) * dt >= min_hover - 1e-9:
            mask[lo:hi] = True
    return mask


def animation_frames(
    n_states: int,
    dt: float,
    fps_max: float,
    hover: np.ndarray | None = None,
    hover_speedup: int = 4,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Indices of the states shown by an animation and which of them are fast-forwarded.

    Parameters
    ----------
    n_states : int
        Number of states :math:`T + 1`.
    dt : float
        Time between states in s.
    fps_max : float
        Largest frame rate: every ``stride = ceil(1 / (fps_max * dt))``-th state is shown,
        so that playing the frames every ``stride * dt`` s is real time.
    hover : ndarray of bool, shape (T+1,), optional
        Hover instants (:func:`hover_mask`); inside them every
        ``stride * hover_speedup``-th state is shown.
    hover_speedup : int
        Playback speed-up of the hover phases (1 keeps real time throughout).

    Returns
    -------
    frames : ndarray of int
        State indices, increasing, first and last state included.
    fast : ndarray of bool
        True for the frames inside a fast-forwarded hover phase.
    stride : int
        States per frame in real-time playback.

    Raises
    ------
    ValueError
        If ``dt`` or ``fps_max`` is not positive, ``hover_speedup`` not an integer >= 1,
        or ``hover`` not of length ``n_states``.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number, got {dt!r}")
    if not fps_max > 0:
        raise ValueError(f"fps_max must be positive, got {fps_max!r}")
    if int(hover_speedup) != hover_speedup or hover_speedup < 1:
        raise ValueError(f"hover_speedup must be an integer >= 1, got {hover_speedup!r}")
    stride = max(1, math.ceil(1.0 / (fps_max * dt) - 1e-9))
    if hover is None:
        hover = np.zeros(n_states, dtype=bool)
    hover = np.asarray(hover, dtype=bool)
    if hover.shape != (n_states,):
        raise ValueError(f"hover must have shape ({n_states},), got {hover.shape}")
    big = stride * int(hover_speedup)
    frames, fast = [], []
    k = 0
    while k < n_states:
        skip = big > stride and bool(hover[k : k + big + 1].all()) and k + big < n_states
        frames.append(k)
        fast.append(skip)
        k += big if skip else stride
    if frames[-1] != n_states - 1:
        frames.append(n_states - 1)
        fast.append(False)
    return np.array(frames, dtype=int), np.array(fast, dtype=bool), stride
