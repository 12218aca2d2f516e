"""The QP boundary anyone can plug into: methods by name, and a user's own QPSolver in SQPOptions."""

from __future__ import annotations

import numpy as np
import pytest

import quadrotor_lib as ql
from quadrotor_lib.engine.solver import InvalidOptionError, QPData, QPSolution, QPSolver, QPStatus, make_qp_solver
from quadrotor_lib.engine.solver.qp.registry import QP_METHODS, qp_method_names


class CountingSolver(QPSolver):
    """A user's method that implements only ``solve``: Clarabel by name, counting its calls."""

    name = "counting clarabel"

    def __init__(self) -> None:
        self.inner, self.calls = make_qp_solver("clarabel"), 0

    def solve(self, data: QPData) -> QPSolution:
        self.calls += 1
        return self.inner.solve(data)


def test_a_user_solver_with_only_solve_reaches_the_default_optimum(plan):
    user = CountingSolver()
    mine = ql.solve_looping(options=ql.SQPOptions(qp_solver=user))
    assert mine.status is ql.SQPStatus.CONVERGED and user.calls >= mine.iterations > 0
    np.testing.assert_allclose(mine.controls, plan.controls, atol=1e-6)
    np.testing.assert_allclose(mine.cost, plan.cost, rtol=1e-9)


@pytest.mark.parametrize("name", ["piqp", "clarabel", "interior-point", "default"])
def test_a_method_by_name_alone_solves_the_looping(plan, name):
    """The name in SQPOptions, or the method make_qp_solver builds from it: the same optimum."""
    for qp_solver in (name, make_qp_solver(name)):
        result = ql.solve_looping(options=ql.SQPOptions(qp_solver=qp_solver))
        assert result.status is ql.SQPStatus.CONVERGED and result.qp_solver == make_qp_solver(name).name
        np.testing.assert_allclose(result.controls, plan.controls, atol=1e-5)


def test_the_registry_names_and_its_errors():
    assert {"default", "active-set", "interior-point"} <= set(QP_METHODS)
    assert "clarabel" in qp_method_names()
    assert make_qp_solver("active-set", max_iterations=7).max_iterations == 7
    with pytest.raises(InvalidOptionError, match="no QP method 'clarabell'"):
        make_qp_solver("clarabell")
    with pytest.raises(InvalidOptionError, match="active-set"):
        make_qp_solver("active-set", iterations=3)
    with pytest.raises(InvalidOptionError, match="tol_gap_abz"):
        make_qp_solver("clarabel", tol_gap_abz=1e-9)
    with pytest.raises(InvalidOptionError, match="neither a QPSolver"):
        ql.SQPOptions(qp_solver=42)
    with pytest.raises(InvalidOptionError, match="default"):  # the cascade's first method needs a budget
        make_qp_solver("default", active_set_iterations=0)
    assert QPSolution(QPStatus.FAILED, "mine", warnings=["a list"]).warnings == ("a list",)
