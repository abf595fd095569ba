r"""The baselines' reshaper (Table 3's "Reshaper"): an MLP from the encoder's latent to ``k`` 3D points.

It plays the role that the vector map + 3D projection play in the equivariant model: the latent
``(B, in_features)`` becomes ``(B, out_features)`` numbers read as ``out_features / 3`` points
(318 points = 954 numbers in the paper preset) or, for the GNN decoder, as one feature per
mesh vertex. No symmetry is built in.

Shapes: ``(B, in_features) -> (B, out_features)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from eqhand.baselines.cnn_encoder import mlp

__all__ = ["MLPReshaper"]


class MLPReshaper(nn.Module):
    """``Linear -> ReLU`` per hidden width, then ``Linear(out_features)``: ``(B, in) -> (B, out)``."""

    def __init__(self, in_features: int = 4096, out_features: int = 954, hidden: Sequence[int] = (2322,)) -> None:
        super().__init__()
        self.in_features, self.out_features = in_features, out_features
        self.net = mlp(in_features, hidden, out_features)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        if z.dim() != 2 or z.shape[1] != self.in_features:
            raise ValueError(f"expected a latent (B, {self.in_features}), got {tuple(z.shape)}")
        return self.net(z)
