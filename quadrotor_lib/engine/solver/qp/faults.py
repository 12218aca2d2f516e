"""Fault injection: a :class:`~.interface.QPSolver` that fails a seeded fraction of its solves.

A controller that is to fly a real vehicle must survive QP failures (a time limit hit, a numerical
breakdown). :class:`RandomQPFailures` wraps the QP solver of every SQP solve started inside
:func:`random_qp_failures` and answers a seeded random fraction ``rate`` of its solves with a
``FAILED`` solution, whichever method would have solved the QP::

    with random_qp_failures(0.1, seed=0) as faults:
        flight = fly(z0, controller, 250)
    print(faults.injected, "of", faults.calls, "QP solves failed")

One random number is drawn per call of the wrapped solver (a cascade's solve counts once, whichever of its
methods answers; an indefinite QP's local solve, its corrected re-solve and its backend solve count once
each), in order, so a run is reproducible from its seed. A failed solve is what the SQP sees when a QP is
not solved: it moves on to its next Hessian candidate, and the subproblem fails when none is left.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

import numpy as np

from .interface import QPData, QPSolution, QPSolver
from .status import QPStatus

__all__ = ["FaultCounter", "RandomQPFailures", "random_qp_failures", "with_faults"]


class FaultCounter:
    """The random stream and the counts of one fault-injection block."""

    def __init__(self, rate: float, seed: int | None = None) -> None:
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"rate must be in [0, 1], got {rate!r}")
        self.rate, self.rng = float(rate), np.random.default_rng(seed)
        self.calls = self.injected = 0

    def fails(self) -> bool:
        """Draw for one solve: True when it is to fail."""
        self.calls += 1
        if self.rng.random() < self.rate:
            self.injected += 1
            return True
        return False


class RandomQPFailures(QPSolver):
    """``inner``, except that a solve fails when ``counter`` says so."""

    def __init__(self, inner: QPSolver, counter: FaultCounter) -> None:
        self.inner, self.counter, self.name = inner, counter, inner.name

    def solve(self, data: QPData) -> QPSolution:
        if self.counter.fails():
            return QPSolution(QPStatus.FAILED, "injected failure", method=self.name)
        return self.inner.solve(data)

    @property
    def finds_kkt_points(self) -> bool:  # type: ignore[override]
        return self.inner.finds_kkt_points


_ACTIVE: ContextVar[FaultCounter | None] = ContextVar("quadrotor_lib_qp_faults", default=None)


def with_faults(solver: QPSolver) -> QPSolver:
    """``solver`` wrapped by the innermost active :func:`random_qp_failures` block (itself outside any)."""
    counter = _ACTIVE.get()
    return solver if counter is None else RandomQPFailures(solver, counter)


@contextmanager
def random_qp_failures(rate: float, seed: int | None = None) -> Iterator[FaultCounter]:
    """Within the block, each QP solve of every SQP solve fails with probability ``rate``; yields the counter."""
    counter = FaultCounter(rate, seed)
    token = _ACTIVE.set(counter)
    try:
        yield counter
    finally:
        _ACTIVE.reset(token)
