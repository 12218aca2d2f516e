"""A parallel map over consecutive chunks, in order, on any ``concurrent.futures`` executor.

The engine of the closed-loop studies (:mod:`~quadrotor_lib.robustness`, ``benchmarks/``): the
results come back in submission order whatever the order in which the tasks complete, so a study
gives the same records on the local process pool, on a Dask cluster
(``distributed.Client(...).get_executor()``) or inline.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed

import numpy as np

from .checks import check_positive_int
from .mpc import plan_arrays
from .solver import SQPResult

__all__ = ["map_chunks"]


def map_chunks(
    task: Callable,
    plan: SQPResult | tuple[np.ndarray, np.ndarray],
    controller_kwargs: dict,
    items: Sequence,
    *,
    executor: Executor | None = None,
    processes: int | None = None,
    chunk_size: int = 10,
    progress: bool = False,
) -> list:
    """``task(plan_arrays, controller_kwargs, chunk)`` over consecutive chunks of ``items``, results in order.

    The engine of :func:`run_study`, public for studies with a task of their own (a
    module-level function returning one result per item, so that it pickles): on
    ``executor``, or a local process pool of ``processes`` workers, or inline for one.
    """
    chunk_size = check_positive_int(chunk_size, "chunk_size")
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise TypeError("executor must be a concurrent.futures.Executor (e.g. ProcessPoolExecutor() or "
                        f"distributed.Client(...).get_executor()) or None, got {type(executor).__name__}")
    plans = plan_arrays(plan)
    items = list(items)
    chunks = [tuple(items[k : k + chunk_size]) for k in range(0, len(items), chunk_size)]
    if executor is None and (processes or os.cpu_count() or 1) <= 1:
        results = [task(plans, controller_kwargs, c) for c in _progress(chunks, progress, len(chunks))]
        return [r for chunk in results for r in chunk]
    own = executor is None
    pool = ProcessPoolExecutor(max_workers=min(len(chunks), processes or os.cpu_count() or 1)) if own else executor
    try:
        futures = [pool.submit(task, plans, controller_kwargs, c) for c in chunks]
        for _ in _progress(as_completed(futures), progress, len(futures)):
            pass
        return [r for f in futures for r in f.result()]
    finally:
        if own:
            pool.shutdown()


def _progress(iterable: Iterable, show: bool, total: int) -> Iterable:
    if not show:
        return iterable
    from tqdm.auto import tqdm

    return tqdm(iterable, total=total, desc="closed-loop runs")
