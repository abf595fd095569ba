"""Input validation shared by the EMLP layers and stages: say what was expected and how to fix it.

The identity checked: an input has the dtype and device of the module's parameters, or, inside a
``torch.autocast`` region of the input's device type, the region's lower-precision dtype (autocast
casts the parameters of each matmul to that dtype itself; the layers then compute in it).
"""

from __future__ import annotations

import torch

__all__ = ["check_features", "check_points"]


def _autocast_dtype(x: torch.Tensor) -> torch.dtype | None:
    """The dtype of the autocast region enabled for ``x``'s device type, else None."""
    kind = x.device.type
    try:
        if torch.is_autocast_enabled(kind):
            return torch.get_autocast_dtype(kind)
    except (RuntimeError, TypeError):  # a device type autocast does not know
        return None
    return None


def _check_dtype(x: torch.Tensor, ref: torch.Tensor, name: str) -> None:
    if not torch.is_floating_point(x):
        raise TypeError(f"{name} expected a floating-point tensor, got dtype {x.dtype}; convert with x.float()")
    if x.dtype != ref.dtype and x.dtype != _autocast_dtype(x):
        raise TypeError(
            f"{name} expected dtype {ref.dtype} (its parameters' dtype), got {x.dtype}; convert the input "
            f"with x.to({ref.dtype}) or the module with copy.deepcopy(module).to({x.dtype})"
        )
    if x.device != ref.device:
        raise RuntimeError(
            f"{name} expected its input on {ref.device} (its parameters' device), got {x.device}; "
            f"move one of them with .to(device)"
        )


def check_features(x: torch.Tensor, size: int, ref: torch.Tensor, name: str) -> None:
    """``x`` must be ``(..., size)`` with the dtype and device of ``ref``."""
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{name} expected a torch.Tensor, got {type(x).__name__}")
    if x.ndim < 1 or x.shape[-1] != size:
        raise ValueError(f"{name} expected an input of shape (..., {size}), got {tuple(x.shape)}")
    _check_dtype(x, ref, name)


def check_points(x: torch.Tensor, n: int, d: int, ref: torch.Tensor, name: str) -> None:
    """``x`` must be ``(B, n, d)`` with the dtype and device of ``ref``."""
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{name} expected a torch.Tensor, got {type(x).__name__}")
    if x.ndim != 3 or x.shape[1:] != (n, d):
        raise ValueError(
            f"{name} expected an input of shape (B, {n}, {d}), got {tuple(x.shape)}"
            + ("; add a batch axis with x[None]" if x.ndim == 2 and tuple(x.shape) == (n, d) else "")
        )
    _check_dtype(x, ref, name)
