"""Data-parallel training with torch.distributed: DDP, launched by ``torchrun``.

``torchrun --nproc-per-node=2 -m eqhand.apps.cli train ...`` sets ``RANK``, ``WORLD_SIZE``,
``LOCAL_RANK``, ``MASTER_ADDR`` and ``MASTER_PORT``; :func:`init_from_env` reads them and starts
the process group with **gloo** on CPU and **nccl** on CUDA (one GPU per local rank). Without
those variables everything runs in one process and the same code paths are used with
``world_size = 1``.

The identity this module keeps: with ``W`` ranks, a global batch of ``b`` samples is split into
``W`` local batches of ``b / W`` (:func:`make_sampler` deals sample ``j`` of the epoch's
permutation to rank ``j mod W``), each rank averages its loss over its local batch and DDP averages
the gradients over ranks, so the update equals the single-process update on the same ``b``
samples (up to float rounding). Two caveats: BatchNorm statistics are per rank (on CUDA
:func:`wrap_model` can convert them to ``SyncBatchNorm``; gloo on CPU has no SyncBatchNorm), and
the epoch's sample count is padded to a multiple of ``W`` by repeating samples.

Only rank 0 logs and writes checkpoints (:attr:`DistContext.is_main`).
"""

from __future__ import annotations

import datetime
import os
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch.utils.data import Dataset, DistributedSampler

from eqhand.errors import EqhandError, UsageError

__all__ = [
    "DistContext",
    "LaunchError",
    "init_from_env",
    "init_process_group",
    "shutdown",
    "make_sampler",
    "wrap_model",
    "local_batch_size",
    "all_reduce_sum",
    "barrier",
    "default_device",
    "parse_device",
]


class LaunchError(EqhandError, RuntimeError):
    """A distributed run was launched without the environment torchrun sets."""


def parse_device(text: str) -> torch.device:
    """The torch device a user named (``cpu``, ``cuda``, ``cuda:N``, ``mps``), refused with a
    :class:`eqhand.errors.UsageError` when it is not a device name or is not present on this machine."""
    try:
        dev = torch.device(text)
    except (RuntimeError, TypeError, ValueError):
        raise UsageError(f"--device {text!r} is not a torch device name", expected="cpu, cuda or cuda:N",
                         fix="leave --device out to use cuda when present, else cpu") from None
    if dev.type == "cuda":
        n = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if n == 0:
            raise UsageError(f"--device {text}: this machine has no usable CUDA GPU", found="torch.cuda.is_available() "
                             "is False", fix="use --device cpu, or leave --device out")
        if dev.index is not None and dev.index >= n:
            raise UsageError(f"--device {text}: there is no GPU {dev.index}", found=f"{n} GPU(s): cuda:0..cuda:{n - 1}",
                             fix="use one of those")
    elif dev.type == "mps" and not (getattr(torch.backends, "mps", None) and torch.backends.mps.is_available()):
        raise UsageError(f"--device {text}: MPS is not available on this machine", fix="use --device cpu")
    elif dev.type not in ("cpu", "mps"):
        raise UsageError(f"--device {text}: eqhand runs on cpu or cuda, not {dev.type}", fix="use --device cpu or cuda")
    return dev


def default_device(local_rank: int = 0) -> torch.device:
    """``cuda:<local_rank>`` when CUDA is present, else ``cpu``."""
    if torch.cuda.is_available():
        return torch.device("cuda", local_rank % torch.cuda.device_count())
    return torch.device("cpu")


@dataclass(frozen=True)
class DistContext:
    """Where this process stands: ``rank`` of ``world_size``, its ``device``, and the backend."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")
    backend: str | None = None

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1


def init_process_group(rank: int, world_size: int, init_method: str, local_rank: int | None = None,
                       device: torch.device | str | None = None, timeout_s: float = 300.0) -> DistContext:
    """Join a process group explicitly (tests use ``init_method="file://..."``)."""
    local_rank = rank if local_rank is None else local_rank
    dev = torch.device(device) if device is not None else default_device(local_rank)
    backend = "nccl" if dev.type == "cuda" else "gloo"
    if dev.type == "cuda":
        torch.cuda.set_device(dev)
    if not dist.is_initialized():
        dist.init_process_group(backend=backend, init_method=init_method, rank=rank, world_size=world_size,
                                timeout=datetime.timedelta(seconds=timeout_s))
    return DistContext(rank=rank, world_size=world_size, local_rank=local_rank, device=dev, backend=backend)


def init_from_env(device: torch.device | str | None = None) -> DistContext:
    """A :class:`DistContext` from torchrun's environment (one process when ``WORLD_SIZE`` is unset or 1)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistContext(device=torch.device(device) if device is not None else default_device())
    missing = [v for v in ("RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT") if v not in os.environ]
    if missing:
        raise LaunchError(
            f"WORLD_SIZE={world} but {missing} are not set: launch distributed runs with "
            f"`torchrun --nproc-per-node={world} -m eqhand.apps.cli train ...`"
        )
    return init_process_group(int(os.environ["RANK"]), world, "env://", local_rank=int(os.environ["LOCAL_RANK"]),
                              device=device)


def shutdown(ctx: DistContext) -> None:
    """Leave the process group (no-op for one process)."""
    if ctx.distributed and dist.is_initialized():
        dist.destroy_process_group()


def local_batch_size(global_batch: int, ctx: DistContext) -> int:
    """``global_batch / world_size``; raises when it does not divide (the update would differ)."""
    if global_batch % ctx.world_size:
        raise UsageError(
            f"batch_size={global_batch} is not divisible by the {ctx.world_size} DDP ranks: each rank takes "
            f"batch_size / world_size samples per step. Choose a batch size that is a multiple of {ctx.world_size}."
        )
    return global_batch // ctx.world_size


def make_sampler(dataset: Dataset, ctx: DistContext, seed: int, shuffle: bool = True) -> DistributedSampler:
    """The epoch-seeded sampler for this rank (also used with one process, so both see the same order).

    Call ``sampler.set_epoch(epoch)`` before each epoch: the permutation is ``randperm`` seeded with
    ``seed + epoch``, which makes resumed runs draw exactly the batches an uninterrupted run draws.
    """
    return DistributedSampler(dataset, num_replicas=ctx.world_size, rank=ctx.rank, shuffle=shuffle,
                              seed=seed, drop_last=False)


def wrap_model(model: torch.nn.Module, ctx: DistContext, sync_batchnorm: bool = True) -> torch.nn.Module:
    """``DistributedDataParallel(model)`` for several ranks (SyncBatchNorm on CUDA); ``model`` itself for one."""
    if not ctx.distributed:
        return model
    if sync_batchnorm and ctx.device.type == "cuda":
        model = torch.nn.SyncBatchNorm.convert_sync_batchnorm(model)
    if ctx.device.type == "cuda":
        return torch.nn.parallel.DistributedDataParallel(model, device_ids=[ctx.device.index])
    return torch.nn.parallel.DistributedDataParallel(model)


def all_reduce_sum(t: torch.Tensor, ctx: DistContext) -> torch.Tensor:
    """Sum ``t`` over ranks (a copy; ``t`` itself for one process)."""
    if not ctx.distributed:
        return t
    out = t.detach().clone().to(ctx.device)
    dist.all_reduce(out, op=dist.ReduceOp.SUM)
    return out


def barrier(ctx: DistContext) -> None:
    if ctx.distributed:
        dist.barrier()
