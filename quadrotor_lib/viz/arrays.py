"""Checks of the array arguments of the plots and animations: time-major only.

Every function of :mod:`quadrotor_lib.viz` takes trajectories time-major, one row per
instant: states ``(T+1, 6)``, controls ``(T, 2)``, positions ``(T+1, 2)``. Nothing is
transposed by guessing from the shape; the course simulator's state-major ``(6, T+1)``
output is converted by the caller (``z.T``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..course.model import NX, PX, PY

__all__ = ["check_time_major", "positions"]


def check_time_major(a: Any, width: int, name: str = "array") -> np.ndarray:
    """Return ``a`` as a float array of shape ``(T, width)``.

    Parameters
    ----------
    a : array_like, shape (T, width)
        One row per instant.
    width : int
        Number of columns expected (6 for states, 2 for controls or positions).
    name : str
        Name of the argument in the error message.

    Returns
    -------
    ndarray, shape (T, width)

    Raises
    ------
    ValueError
        If ``a`` is not 2-D with ``width`` columns (the message suggests ``.T`` when the
        array has ``width`` rows instead).
    """
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 2 and arr.shape[1] == width:
        return arr
    hint = f"; transpose it ({name}.T) if it is state-major" if arr.ndim == 2 and arr.shape[0] == width else ""
    raise ValueError(f"{name} must be time-major with shape (T, {width}), got {arr.shape}{hint}")


def positions(a: Any, name: str = "array") -> np.ndarray:
    """Positions :math:`(p_x, p_y)`, shape ``(T, 2)``, of states ``(T, 6)`` or of positions ``(T, 2)``.

    Parameters
    ----------
    a : array_like, shape (T, 6) or (T, 2)
        States :math:`[p_x, v_x, p_y, v_y, \\theta, \\omega]` or positions.
    name : str
        Name of the argument in the error message.

    Returns
    -------
    ndarray, shape (T, 2)

    Raises
    ------
    ValueError
        If ``a`` has neither 6 nor 2 columns.
    """
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 2 and arr.shape[1] == NX:
        return arr[:, [PX, PY]]
    if arr.ndim == 2 and arr.shape[1] == 2:
        return arr
    hint = f"; transpose it ({name}.T) if it is state-major" if arr.ndim == 2 and arr.shape[0] in (NX, 2) else ""
    raise ValueError(f"{name} must be states (T, {NX}) or positions (T, 2), got shape {arr.shape}{hint}")
