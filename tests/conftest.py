"""Shared fixtures: the Part-1 and Bonus plans, solved once per test run."""

from __future__ import annotations

import pytest

from quadrotor_lib.course.looping import solve_looping


@pytest.fixture(scope="session")
def plan():
    """The Part-1 looping plan (N = 250)."""
    result = solve_looping()
    assert result.converged, result
    return result


@pytest.fixture(scope="session")
def bonus_plan():
    """The Bonus plan: the looping with a positive altitude (p_y >= 0)."""
    result = solve_looping(min_altitude=0.0)
    assert result.converged, result
    return result
