"""Worker plumbing of the generator: a spawned pool with one thread per worker, an ordered map with a
bounded window, and a progress bar that is silent where stderr is not a terminal.

``ordered_bounded(pool, fn, tasks, window)`` yields ``fn(t)`` for each task in order, with at most
``window`` tasks in flight, so memory does not grow with the number of tasks.
"""

from __future__ import annotations

import collections
import os
from collections.abc import Iterable, Iterator

__all__ = ["ordered_bounded", "spawn_pool", "progress_bar"]


def ordered_bounded(pool, fn, tasks: Iterable, window: int) -> Iterator:
    """``map(fn, tasks)`` on ``pool``, in order, with at most ``window`` tasks in flight (``Pool.imap``
    would read the whole task iterator ahead)."""
    pending: collections.deque = collections.deque()
    for t in tasks:
        pending.append(pool.apply_async(fn, (t,)))
        if len(pending) >= window:
            yield pending.popleft().get()
    while pending:
        yield pending.popleft().get()


def spawn_pool(workers: int):
    """A ``spawn`` pool of ``workers`` processes, each started with one BLAS / OpenMP thread."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    saved = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    try:
        for k in saved:
            os.environ[k] = "1"
        return ctx.Pool(workers)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def progress_bar(total: int, enabled: bool, *, desc: str, unit: str):
    """A tqdm bar of ``total`` steps, or one that does nothing when not ``enabled``."""
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    # disable=None: no bar when stderr is not a terminal (CI logs), one bar otherwise
    return tqdm(total=total, unit=unit, desc=desc, disable=None, mininterval=0.5)
