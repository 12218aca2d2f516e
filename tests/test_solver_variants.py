"""The SQP on the held-out variants of ``bench_sqp`` (other starts and horizons of the example systems, chosen
before any change of the session that added them and never tuned on): with the default options and the benchmark's
500 iterations it converges on each, to a trajectory that meets the dynamics."""

import numpy as np
import pytest

pytest.importorskip("casadi")  # bench_sqp_cases imports the reference solvers

from bench_sqp_cases import HELD_OUT_SYSTEMS  # noqa: E402

from quadrotor_lib.engine.solver import SQPOptions, SQPStatus, solve_sqp  # noqa: E402


@pytest.mark.parametrize("case", HELD_OUT_SYSTEMS, ids=[case[0] for case in HELD_OUT_SYSTEMS])
def test_the_sqp_converges_within_500_iterations_on_every_held_out_variant(case):
    _, build, _, overrides, has_hessian = case
    problem = build(jacobians_only=True, **overrides) if has_hessian else build(**overrides)
    U0 = np.zeros((problem.horizon, problem.nu))
    result = solve_sqp(problem, problem.rollout(U0), U0, options=SQPOptions(max_iterations=500))
    assert result.status is SQPStatus.CONVERGED, result.message
    # recomputed from the returned trajectory, not read from the solver's own measures
    assert np.abs(problem.dynamics_defects(result.states, result.controls)).max() <= 1e-7
