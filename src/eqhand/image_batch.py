"""The models' input contract: an image batch ``(B, C, H, W)``, float, square, ``H`` divisible by ``m``.

Every model of the registry (and each encoder) maps such a batch to meshes; ``m = 2**num_blocks``
(32 for five 2x2 poolings), because each pooling halves an even side exactly. :func:`check_image`
is the one check, with an error that names the shape found and a size that would do.
"""

from __future__ import annotations

import torch

__all__ = ["check_image"]


def check_image(x: torch.Tensor, *, channels: int = 3, multiple: int = 32) -> None:
    """Raise ``ValueError`` unless ``x`` is ``(B, channels, H, W)`` with ``H == W`` divisible by ``multiple``."""
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"expected a torch.Tensor image batch (B, {channels}, H, W), got {type(x).__name__}")
    ok = (
        x.dim() == 4
        and x.shape[1] == channels
        and x.shape[2] == x.shape[3]
        and x.shape[2] > 0
        and x.shape[2] % multiple == 0
    )
    if not ok:
        side = x.shape[-1] if x.dim() >= 2 else multiple
        raise ValueError(
            f"expected (B, {channels}, H, W) with H = W divisible by {multiple}, got {tuple(x.shape)}; "
            f"give {channels}-channel images cropped or resized to a square side that is a multiple "
            f"of {multiple} (e.g. {multiple * max(1, round(side / multiple))})"
        )
    if not torch.is_floating_point(x):
        raise TypeError(f"expected a floating-point image in [0, 1], got dtype {x.dtype}; use x.float() / 255")
