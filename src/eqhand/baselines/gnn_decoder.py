r"""The GNN baseline's decoder (Table 3's GNN "Decoder", 0.56 M): Chebyshev convolutions on the mesh.

As Ge et al. (2019): graph convolutions with Chebyshev filters (K = 3) on the hand mesh's own
topology, the inductive bias of locality. The reshaper's ``in_features`` numbers are read as
``in_features / N`` features per vertex (one per vertex in the presets, 954 = N), then
``ChebConv -> ReLU`` per hidden width and a last ``ChebConv`` to the 3 coordinates.

Shapes: ``(B, in_features) -> (B, N, 3)``; ``laplacian`` ``(N, N)`` from
:func:`eqhand.baselines.chebyshev.chebyshev_laplacian` (kept as a non-persistent buffer: it is
topology, not a learned weight, and is rebuilt from the template).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from eqhand.baselines.chebyshev import ChebConv

__all__ = ["GNNDecoder"]


class GNNDecoder(nn.Module):
    """Chebyshev graph-convolution decoder: ``(B, in_features) -> (B, N, 3)``.

    **Arguments:**

    - ``laplacian``: the rescaled mesh Laplacian ``(N, N)`` (sparse or dense).
    - ``in_features``: the reshaper's output size, a multiple of ``N``.
    - ``hidden``: channels of the hidden graph convolutions; ``K``: Chebyshev terms per filter.
    """

    def __init__(self, laplacian: torch.Tensor, in_features: int = 954, hidden: Sequence[int] = (304, 304, 304), K: int = 3) -> None:
        super().__init__()
        if laplacian.dim() != 2 or laplacian.shape[0] != laplacian.shape[1]:
            raise ValueError(f"expected a square Laplacian (N, N), got {tuple(laplacian.shape)}")
        n = laplacian.shape[0]
        if in_features % n:
            raise ValueError(
                f"the reshaper's {in_features} outputs must split evenly over the mesh's {n} vertices; "
                f"set the reshaper's out_features to a multiple of {n}"
            )
        self.num_vertices, self.in_features = n, in_features
        self.register_buffer("laplacian", laplacian, persistent=False)
        widths = [in_features // n, *hidden, 3]
        self.convs = nn.ModuleList(ChebConv(a, b, K) for a, b in zip(widths[:-1], widths[1:]))

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        if h.dim() != 2 or h.shape[1] != self.in_features:
            raise ValueError(f"expected (B, {self.in_features}) from the reshaper, got {tuple(h.shape)}")
        x = h.reshape(h.shape[0], self.num_vertices, -1)
        for i, conv in enumerate(self.convs):
            x = conv(x, self.laplacian)
            if i < len(self.convs) - 1:
                x = torch.relu(x)
        return x
