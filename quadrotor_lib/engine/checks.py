"""Argument checks shared by every module: one place for the messages users see.

Each check returns the value converted to the type the library uses and raises
``TypeError`` (wrong kind of object) or ``ValueError`` (right kind, wrong value) with a
message that names the argument and says what was expected.
"""

from __future__ import annotations

import numpy as np

__all__ = ["check_positive_int", "check_nonnegative_int", "check_real", "check_vector"]


def _is_int(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | np.integer)


def check_positive_int(value, name: str) -> int:
    """Return ``value`` as an int; ValueError naming ``name`` unless it is an integer >= 1."""
    if not _is_int(value) or value < 1:
        raise ValueError(f"{name} must be >= 1 (an integer), got {value!r}")
    return int(value)


def check_nonnegative_int(value, name: str) -> int:
    """Return ``value`` as an int; ValueError naming ``name`` unless it is an integer >= 0."""
    if not _is_int(value) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def check_real(value, name: str, *, minimum: float | None = None, strict: bool = False) -> float:
    """Return ``value`` as a finite float, optionally ``>= minimum`` (``> minimum`` when ``strict``).

    TypeError naming ``name`` for a non-number (booleans included), ValueError for a
    non-finite value or one below the minimum.
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {minimum:g}, got {value!r}")
    return value


def check_vector(value, name: str, size: int, *, minimum: float | None = None) -> np.ndarray:
    """Return ``value`` as a finite float array of shape ``(size,)`` (a scalar is broadcast)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ValueError(f"{name} must be a number or have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {arr}")
    if minimum is not None and np.any(arr < minimum):
        raise ValueError(f"{name} must be >= {minimum:g} in every entry, got {arr}")
    return arr
