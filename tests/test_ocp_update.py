"""The checked update API of OptimalControlProblem (what MPC changes between steps)."""

from __future__ import annotations

import numpy as np
import pytest

from quadrotor_lib.course.model import QuadrotorParams
from quadrotor_lib.course.quadrotor import quadrotor_ocp

N = 5


def problem(soft=True):
    p = QuadrotorParams()
    return quadrotor_ocp(p, N, np.zeros(6), Q=np.eye(6), R=np.eye(2), Q_terminal=np.eye(6), x_ref=np.zeros((N + 1, 6)),
                         u_ref=np.zeros((N, 2)), min_altitude=0.0, state_bound_penalty=1e3 if soft else None)


def test_update_changes_data_and_returns_the_problem():
    prob = problem()
    x_min = prob.x_min.copy()
    x_min[:, 2] = 0.5
    out = prob.update(x0=np.ones(6), x_ref=np.ones((N + 1, 6)), u_ref=np.full(2, 3.0), x_min=x_min)
    assert out is prob
    np.testing.assert_array_equal(prob.x0, np.ones(6))
    np.testing.assert_array_equal(prob.u_ref, np.full((N, 2), 3.0))
    np.testing.assert_array_equal(prob.x_min[:, 2], 0.5)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"x0": np.zeros(5)}, "x0"),
        ({"x0": np.full(6, np.nan)}, "x0"),
        ({"x_ref": np.zeros((N, 6))}, "x_ref"),
        ({"u_ref": np.full((N, 2), np.inf)}, "u_ref"),
        ({"x_min": np.zeros((N + 1, 6))}, "finite exactly"),
    ],
)
def test_update_rejects_bad_data_and_leaves_the_problem_unchanged(kwargs, match):
    prob = problem()
    before = prob.x0.copy(), prob.x_ref.copy(), prob.x_min.copy()
    with pytest.raises(ValueError, match=match):
        prob.update(**kwargs)
    for a, b in zip(before, (prob.x0, prob.x_ref, prob.x_min), strict=True):
        np.testing.assert_array_equal(a, b)


def test_update_keeps_hard_bounds_feasible():
    prob = problem(soft=False)
    with pytest.raises(ValueError, match="infeasible"):
        prob.update(x0=np.array([0, 0, -1.0, 0, 0, 0]))
    with pytest.raises(ValueError, match="x_max"):
        prob.update(x_max=np.zeros((N + 1, 6)))
