r"""Training precision: float32, or bfloat16 autocast where the CPU has native bf16 instructions.

``bf16`` runs the model's forward pass (and so its backward pass, which autograd records in the
same dtypes) under ``torch.autocast(device, dtype=torch.bfloat16)``; the prediction is cast back to
float32 before the loss, so the loss and its reduction, the master weights, their gradients and
Adam's state stay float32. Evaluation and every equivariance check run without autocast, in the
module's own dtype. ``fp32`` runs everything in float32. ``auto`` resolves once, when training
starts, to ``bf16`` on a CUDA device that supports it, or on a CPU whose ``/proc/cpuinfo`` flags list
``avx512_bf16`` or ``amx_bf16`` (native bf16 dot products), else ``fp32`` (bf16 on a CPU without them
is emulated by oneDNN/ATen: slower than float32, measured in docs/PERFORMANCE.md).

Identity (what a bf16 step keeps): the parameters and the optimiser state are float32 before and
after a step, ``loss.dtype == float32``; only the operations autocast lists run in bf16.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import torch

from eqhand.errors import UsageError
from eqhand.presets import PRECISIONS

__all__ = ["PRECISIONS", "BF16_FLAGS", "cpu_bf16", "resolve_precision", "precision_record", "resumed_precision",
           "autocast", "describe"]
#: ``/proc/cpuinfo`` flags that mean native bf16 arithmetic on an x86-64 CPU.
BF16_FLAGS = ("avx512_bf16", "amx_bf16")


def _cpu_flags(cpuinfo: str | Path = "/proc/cpuinfo") -> set[str]:
    try:
        for line in Path(cpuinfo).read_text().splitlines():
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def cpu_bf16(cpuinfo: str | Path = "/proc/cpuinfo") -> tuple[bool, str]:
    """``(native, reason)``: whether the CPU has native bf16 instructions, and the evidence."""
    flags = _cpu_flags(cpuinfo)
    if not flags:
        return False, f"no CPU flags readable in {cpuinfo}"
    have = [f for f in BF16_FLAGS if f in flags]
    if have:
        return True, f"CPU flags {', '.join(have)}"
    return False, f"the CPU flags list neither {' nor '.join(BF16_FLAGS)}"


def resolve_precision(precision: str, device: torch.device | str = "cpu",
                      cpuinfo: str | Path = "/proc/cpuinfo") -> tuple[str, str]:
    """``(resolved, reason)`` with ``resolved`` in ``("bf16", "fp32")``; ``auto`` picks bf16 where it is native."""
    if precision not in PRECISIONS:
        raise UsageError(f"precision: expected one of {', '.join(PRECISIONS)}, found {precision!r}",
                         fix="pass --precision auto, bf16 or fp32")
    device = torch.device(device)
    if precision != "auto":
        return precision, "asked for"
    if device.type == "cuda":
        ok = torch.cuda.is_bf16_supported()
        return ("bf16" if ok else "fp32"), f"CUDA device {'supports' if ok else 'does not support'} bf16"
    native, why = cpu_bf16(cpuinfo)
    return ("bf16" if native else "fp32"), why


def precision_record(precision: str, device: torch.device | str = "cpu") -> dict[str, str]:
    """``{"asked", "used", "reason"}``: what a run records in its checkpoint (``extra["precision"]``)."""
    used, why = resolve_precision(precision, device)
    return {"asked": precision, "used": used, "reason": why}


def resumed_precision(saved: Mapping[str, Any] | None) -> dict[str, str]:
    """The record a resumed run keeps: the checkpoint's, or float32 for a run from before the option."""
    if saved is None:
        return {"asked": "fp32", "used": "fp32", "reason": "a run from before the precision option (float32)"}
    if saved.get("used") not in ("bf16", "fp32"):
        raise UsageError(f"checkpoint precision record: expected used = bf16 or fp32, found {saved.get('used')!r}",
                         fix="the checkpoint was not written by eqhand train; start the run again (--overwrite)")
    return {k: str(v) for k, v in saved.items()}


@contextlib.contextmanager
def autocast(precision: str, device: torch.device | str = "cpu") -> Iterator[None]:
    """``torch.autocast(device, bfloat16)`` for ``"bf16"``, nothing for ``"fp32"``."""
    if precision == "fp32":
        yield
        return
    if precision != "bf16":
        raise ValueError(f"autocast: expected a resolved precision 'bf16' or 'fp32', found {precision!r}")
    with torch.autocast(torch.device(device).type, dtype=torch.bfloat16):
        yield


def describe(record: Mapping[str, Any]) -> str:
    """One line for a log: what the asked precision became and why (a :func:`precision_record`)."""
    if record["asked"] == "auto":
        return f"precision auto -> {record['used']} ({record['reason']})"
    return f"precision {record['used']}"
