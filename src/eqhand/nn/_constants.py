"""Constant float64 tensors (equivariant bases) kept exact across ``module.to(dtype)``.

A basis stored as a float32 buffer and later cast to float64 would carry float32 rounding
(~1e-7) into float64 equivariance checks. The bases are therefore held as float64 CPU masters
outside the module's buffers and cast on demand, one cached copy per (dtype, device).
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["ConstantTable"]


class ConstantTable:
    """Named float64 masters with per-``(dtype, device)`` cached copies."""

    def __init__(self) -> None:
        self._masters: dict[str, torch.Tensor] = {}
        self._copies: dict[tuple[str, torch.dtype, torch.device], torch.Tensor] = {}

    def add(self, name: str, value: np.ndarray) -> None:
        self._masters[name] = torch.as_tensor(np.array(value, dtype=np.float64))
        self._copies = {k: v for k, v in self._copies.items() if k[0] != name}

    def get(self, name: str, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
        key = (name, dtype, torch.device(device))
        out = self._copies.get(key)
        if out is None:
            out = self._masters[name].to(device=device, dtype=dtype)
            self._copies[key] = out
        return out

    def master(self, name: str) -> torch.Tensor:
        return self._masters[name]

    def __contains__(self, name: str) -> bool:
        return name in self._masters
