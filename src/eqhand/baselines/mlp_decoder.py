r"""The MLP baseline's decoder (Table 3's MLP "Decoder", 45.80 M): the reshaper's points -> the mesh.

A fully connected network from ``in_features`` numbers (318 points x 3 in the paper preset) to
``out_points x 3`` vertex coordinates, in model units (the baseline multiplies by its output
scale). Every vertex depends on every input: the paper's "fully connected" alternative to a GNN.

Shapes: ``(B, in_features) -> (B, out_points, 3)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from eqhand.baselines.cnn_encoder import mlp

__all__ = ["MLPDecoder"]


class MLPDecoder(nn.Module):
    """``(B, in_features) -> (B, out_points, 3)`` through hidden widths ``hidden`` (ReLU)."""

    def __init__(self, in_features: int = 954, out_points: int = 954, hidden: Sequence[int] = (12000,)) -> None:
        super().__init__()
        self.in_features, self.out_points = in_features, out_points
        self.net = mlp(in_features, hidden, 3 * out_points)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        if h.dim() != 2 or h.shape[1] != self.in_features:
            raise ValueError(f"expected (B, {self.in_features}) from the reshaper, got {tuple(h.shape)}")
        return self.net(h).reshape(h.shape[0], self.out_points, 3)
