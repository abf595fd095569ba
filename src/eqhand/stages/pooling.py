r"""The encoder's 2x2 downsampling, three ways: max (the paper's), average, anti-aliased average.

Each maps a field of regular C_N fields on an even ``2n x 2n`` grid to ``n x n`` and commutes
with the fibre permutation channel-wise, so

.. math::  P(g . f) = g . P(f) \quad \text{exactly for the rotations by multiples of 90 degrees}

(the aligned 2x2 windows map onto each other on an even grid), and approximately for the odd
multiples of 45 degrees. How approximately is what differs:

* ``"max"``: ``PointwiseMaxPool2D(2)``, the paper's. A max is not band-limited: it aliases, and
  each max pool multiplies the encoder's 45-degree error (measured in ``properties/test_encoder.py``).
* ``"average"``: ``PointwiseAvgPool2D(2)`` (a 2x2 box filter, then subsampling).
* ``"antialiased"``: escnn's ``PointwiseAvgPoolAntialiased2D`` (a Gaussian blur, ``sigma``) at
  stride 1, then the 2x2 average. escnn's own module at stride 2 samples pixels ``0, 2, 4, ...``,
  which a 90-degree rotation maps onto the odd pixels on an even grid (the stride-2 trap of
  :mod:`eqhand.stages.encoder`); blurring first and box-averaging second keeps the 2x2 alignment.

escnn has no ``export()`` for either average pool; :class:`Downsample2x` exports itself to plain
torch (``conv2d`` with the blur filter, ``avg_pool2d``), tested against the live module.
"""

from __future__ import annotations

from typing import Literal

import torch
import torch.nn.functional as F
from escnn import nn as enn
from ..errors import UsageError

__all__ = ["Downsample2x", "POOLINGS", "Pooling"]

Pooling = Literal["max", "average", "antialiased"]
POOLINGS = ("max", "average", "antialiased")


class Downsample2x(enn.EquivariantModule):
    """2x2 downsampling of ``field_type`` by ``pooling`` (module docstring); ``sigma`` for the blur.

    Shapes: ``(B, C, 2n, 2n) -> (B, C, n, n)``.
    """

    def __init__(self, field_type: enn.FieldType, pooling: Pooling = "max", sigma: float = 0.66) -> None:
        super().__init__()
        if pooling not in POOLINGS:
            raise UsageError(f"`pooling` must be one of {POOLINGS}, got {pooling!r}")
        self.in_type = self.out_type = field_type
        self.pooling = pooling
        if pooling == "max":
            self.pool = enn.PointwiseMaxPool2D(field_type, 2)
        else:
            self.pool = enn.PointwiseAvgPool2D(field_type, 2)
        self.blur = None
        if pooling == "antialiased":
            self.blur = enn.PointwiseAvgPoolAntialiased2D(field_type, sigma=sigma, stride=1)
            # A constant of the module, not a weight: rebuilt from sigma, never saved.
            self.blur.register_buffer("filter", self.blur.filter, persistent=False)

    def forward(self, x: enn.GeometricTensor) -> enn.GeometricTensor:
        if self.blur is not None:
            x = self.blur(x)
        return self.pool(x)

    def evaluate_output_shape(self, input_shape: tuple[int, ...]) -> tuple[int, ...]:
        b, c, h, w = input_shape
        return (b, c, h // 2, w // 2)

    def export(self) -> torch.nn.Module:
        """A plain-torch copy: ``max_pool2d`` / ``avg_pool2d``, after a depthwise blur ``conv2d``."""
        if self.pooling == "max":
            return self.pool.export()
        blur = None
        if self.blur is not None:
            blur = (self.blur.filter.detach().clone(), self.blur.padding)
        return _ExportedDownsample(blur).eval()


class _ExportedDownsample(torch.nn.Module):
    def __init__(self, blur: tuple[torch.Tensor, tuple[int, int]] | None) -> None:
        super().__init__()
        self.padding = None if blur is None else blur[1]
        self.register_buffer("filter", None if blur is None else blur[0], persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.filter is not None:
            x = F.conv2d(x, self.filter.to(x.dtype), padding=self.padding, groups=x.shape[1])
        return F.avg_pool2d(x, 2)
