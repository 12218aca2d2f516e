"""Fault injection for the QP layer: make a fraction of the QP solves fail, reproducibly.

A controller that is to fly a real vehicle must survive QP failures (a time limit hit, a
numerical breakdown). :func:`random_qp_failures` replaces the SQP's subproblem solve (the
active-set path and the backend call together, :func:`~quadrotor_lib.solver.subproblem.solve_subproblem`)
by a wrapper that answers a seeded random fraction of the calls with a failed subproblem,
exactly what the solver sees when a QP is not solved, whichever path would have solved it::

    with random_qp_failures(0.1, seed=0) as faults:
        flight = fly(z0, controller, 250)
    print(faults.injected, "of", faults.calls, "QP solves failed")

To make the backend itself fail (and test the qpsolvers glue), monkeypatch
:func:`qpsolvers.solve_problem` and set ``SQPOptions(active_set_iterations=0)`` so that
every QP reaches it.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from . import driver
from .subproblem import Subproblem

__all__ = ["RandomQPFailures", "random_qp_failures"]


class RandomQPFailures:
    """A subproblem solve that fails on a random fraction ``rate`` of its calls (seeded)."""

    def __init__(self, real, rate: float, seed: int | None = None) -> None:
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"rate must be in [0, 1], got {rate!r}")
        self.real, self.rate, self.rng = real, float(rate), np.random.default_rng(seed)
        self.calls = self.injected = 0

    def __call__(self, qp, *args, **kwargs) -> Subproblem:
        self.calls += 1
        if self.rng.random() < self.rate:
            self.injected += 1
            return Subproblem.failed("injected failure", qp.n_bounds)
        return self.real(qp, *args, **kwargs)


@contextmanager
def random_qp_failures(rate: float, seed: int | None = None) -> Iterator[RandomQPFailures]:
    """Within the block, each QP subproblem fails with probability ``rate``; yields the counter."""
    real = driver.solve_subproblem
    faults = RandomQPFailures(real, rate, seed)
    driver.solve_subproblem = faults
    try:
        yield faults
    finally:
        driver.solve_subproblem = real
