"""Fault injection for the QP layer: make a fraction of the backend calls fail, reproducibly.

A controller that is to fly a real vehicle must survive QP failures (a time limit hit, a
numerical breakdown). :func:`random_qp_failures` replaces :func:`qpsolvers.solve_problem`,
the one entry point the solver calls, by a wrapper that answers a seeded random fraction
of the calls with a failed :class:`qpsolvers.Solution` (``found=False``), exactly what a
backend that did not converge returns::

    with random_qp_failures(0.1, seed=0) as faults:
        flight = fly(z0, controller, 250)
    print(faults.injected, "of", faults.calls, "QP solves failed")
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import qpsolvers

__all__ = ["RandomQPFailures", "random_qp_failures"]


class RandomQPFailures:
    """``qpsolvers.solve_problem`` that fails on a random fraction ``rate`` of its calls (seeded)."""

    def __init__(self, real, rate: float, seed: int | None = None) -> None:
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"rate must be in [0, 1], got {rate!r}")
        self.real, self.rate, self.rng = real, float(rate), np.random.default_rng(seed)
        self.calls = self.injected = 0

    def __call__(self, problem, *args, **kwargs):
        self.calls += 1
        if self.rng.random() < self.rate:
            self.injected += 1
            return qpsolvers.Solution(problem, found=False)
        return self.real(problem, *args, **kwargs)


@contextmanager
def random_qp_failures(rate: float, seed: int | None = None) -> Iterator[RandomQPFailures]:
    """Within the block, each QP solve fails with probability ``rate``; yields the counter."""
    real = qpsolvers.solve_problem
    faults = RandomQPFailures(real, rate, seed)
    qpsolvers.solve_problem = faults
    try:
        yield faults
    finally:
        qpsolvers.solve_problem = real
