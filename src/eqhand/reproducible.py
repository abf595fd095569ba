"""Reproducible training: the seeds and torch's deterministic mode.

The identity it serves: two runs with the same seed on the same machine, threads and device
compute the same losses and weights bit for bit (on the CPU; CUDA warns where a kernel has no
deterministic version). :func:`seed_everything` seeds python's ``random``, numpy's global
generator and torch; :func:`deterministic` switches ``torch.use_deterministic_algorithms`` on
for a block; :func:`seed_worker` seeds a DataLoader worker from ``(base, worker_id)``.
"""

from __future__ import annotations

import contextlib
import os
import random
from collections.abc import Iterator

import numpy as np
import torch

__all__ = ["deterministic", "seed_everything", "seed_worker"]


def seed_everything(seed: int) -> None:
    """Seed python's ``random``, numpy's global generator and torch (CPU and CUDA)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


@contextlib.contextmanager
def deterministic(enabled: bool = True) -> Iterator[None]:
    """``torch.use_deterministic_algorithms(True)`` inside the block, the previous setting after it.

    On CUDA it sets ``CUBLAS_WORKSPACE_CONFIG`` and uses ``warn_only`` (some CUDA kernels have no
    deterministic version); on the CPU it is strict.
    """
    if not enabled:
        yield
        return
    prev = torch.are_deterministic_algorithms_enabled()
    prev_warn = torch.is_deterministic_algorithms_warn_only_enabled()
    prev_bench = torch.backends.cudnn.benchmark
    cuda = torch.cuda.is_available()
    if cuda:
        os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    torch.use_deterministic_algorithms(True, warn_only=cuda)
    torch.backends.cudnn.benchmark = False
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(prev, warn_only=prev_warn)
        torch.backends.cudnn.benchmark = prev_bench


def seed_worker(worker_id: int, base: int) -> None:
    """A DataLoader worker's seeds, from ``base`` (the run's seed and epoch) and its id."""
    s = (base + 1_000_003 * worker_id) % 2**32
    random.seed(s)
    np.random.seed(s)
    torch.manual_seed(s)
