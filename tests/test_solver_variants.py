"""The default SQP on the held-out variants of ``bench_sqp`` (other starts and horizons of the example systems,
chosen before any tuning and never tuned on): it converges on each, to a point that meets the dynamics."""

import numpy as np
import pytest

pytest.importorskip("casadi")  # bench_sqp_cases imports the reference solvers

from bench_sqp_cases import HELD_OUT_SYSTEMS  # noqa: E402

from quadrotor_lib.engine.solver import SQPOptions, SQPStatus, solve_sqp  # noqa: E402


@pytest.mark.parametrize("case", HELD_OUT_SYSTEMS, ids=[case[0] for case in HELD_OUT_SYSTEMS])
def test_the_default_solver_converges_on_every_held_out_variant(case):
    _, build, _, overrides, has_hessian = case
    problem = build(jacobians_only=True, **overrides) if has_hessian else build(**overrides)
    U0 = np.zeros((problem.horizon, problem.nu))
    result = solve_sqp(problem, problem.rollout(U0), U0, options=SQPOptions(max_iterations=500))
    assert result.status is SQPStatus.CONVERGED, result.message
    assert result.primal_infeasibility <= SQPOptions().tol_primal
    assert np.all(result.controls >= problem.u_min - 1e-9) and np.all(result.controls <= problem.u_max + 1e-9)
