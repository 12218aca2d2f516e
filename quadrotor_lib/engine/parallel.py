"""A parallel map of any task over consecutive chunks, in order, on any ``concurrent.futures`` executor.

The results come back in submission order whatever the order in which the tasks complete, so a study
(the course's :mod:`~quadrotor_lib.course.robustness` is one) gives the same results on the local
process pool, on a Dask cluster (``distributed.Client(...).get_executor()``) or inline.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed

from .checks import check_positive_int

__all__ = ["map_chunks"]


def map_chunks(
    task: Callable[[tuple], Sequence],
    items: Iterable,
    *,
    executor: Executor | None = None,
    processes: int | None = None,
    chunk_size: int = 10,
    progress: bool = False,
) -> list:
    """``task(chunk)`` over consecutive chunks (tuples) of ``items``; the results, one per item, in order.

    ``task`` returns one result per item of its chunk and pickles (a module-level function, or a
    :func:`functools.partial` of one with picklable arguments). It runs on ``executor`` (anything with
    ``submit``: a ``concurrent.futures`` executor, ``distributed.Client(...).get_executor()``), or a
    local process pool of ``processes`` workers (all cores by default), or inline for one.
    """
    chunk_size = check_positive_int(chunk_size, "chunk_size")
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise TypeError("executor must be a concurrent.futures.Executor (e.g. ProcessPoolExecutor() or "
                        f"distributed.Client(...).get_executor()) or None, got {type(executor).__name__}")
    items = list(items)
    chunks = [tuple(items[k : k + chunk_size]) for k in range(0, len(items), chunk_size)]
    if executor is None and (processes or os.cpu_count() or 1) <= 1:
        results = [task(c) for c in _progress(chunks, progress, len(chunks))]
        return [r for chunk in results for r in chunk]
    own = executor is None
    pool = ProcessPoolExecutor(max_workers=min(len(chunks), processes or os.cpu_count() or 1)) if own else executor
    try:
        futures = [pool.submit(task, c) for c in chunks]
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
