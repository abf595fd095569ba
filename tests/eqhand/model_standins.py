"""Exactly equivariant stand-ins for the 3D projection and the decoder, and test images (tests only).

They have the interfaces of ``eqhand.stages.Projection3D`` / ``Decoder`` so that the model's
assembly, the camera frame and the end-to-end law can be tested on their own:

* ``StandinProjection``: ``(B, v, 2) -> (B, k, 3)``, ``xy = gate(|v|) * (W v)``, ``z = tanh(A |v|)``:
  SO(2)-equivariant (linear mixing over the vector index, gates and z built from invariant norms).
* ``StandinDecoder``: ``(B, k, 3) -> (B, n, 3)``, ``y = (1 + tanh(A |p|)) * (W p)``: SO(3)-equivariant.
"""

from __future__ import annotations

import torch
from torch import nn

from eqcheck.groups import SO2, SO3
from eqcheck.representations import irrep, trivial, vector


class StandinProjection(nn.Module):
    def __init__(self, in_vectors: int, out_points: int) -> None:
        super().__init__()
        self.mix = nn.Parameter(torch.randn(out_points, in_vectors) / in_vectors**0.5)
        self.gate = nn.Linear(in_vectors, out_points)
        self.depth = nn.Linear(in_vectors, out_points)
        self.in_vectors, self.out_points = in_vectors, out_points
        self.in_rep = in_vectors * irrep(SO2(), 1)
        self.out_rep = out_points * (irrep(SO2(), 1) + trivial(SO2()))

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        norms = v.norm(dim=-1)
        xy = torch.einsum("kv,bvi->bki", self.mix, v) * torch.sigmoid(self.gate(norms))[..., None]
        z = torch.tanh(self.depth(norms))[..., None]
        return torch.cat([xy, z], dim=-1)


class StandinDecoder(nn.Module):
    def __init__(self, in_points: int, out_points: int = 954) -> None:
        super().__init__()
        self.mix = nn.Parameter(torch.randn(out_points, in_points) / in_points**0.5)
        self.gate = nn.Linear(in_points, out_points)
        self.in_rep, self.out_rep = in_points * vector(SO3()), out_points * vector(SO3())

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        y = torch.einsum("nk,bki->bni", self.mix, p)
        return y * (1 + torch.tanh(self.gate(p.norm(dim=-1))))[..., None]


def blob_images(n: int, size: int, seed: int = 0) -> torch.Tensor:
    """``(n, 3, size, size)`` smooth test images in [0, 1]: three coloured Gaussian blobs each.

    Structured, anisotropic images: unlike i.i.d. noise (statistically isotropic, so nearly no
    frequency-1 content), their orientation is visible, so a 45-degree error is meaningful.
    """
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(size, dtype=torch.float64) - (size - 1) / 2
    v, u = torch.meshgrid(t, t, indexing="ij")
    out = torch.zeros(n, 3, size, size, dtype=torch.float64)
    for i in range(n):
        for _ in range(3):
            c = (torch.rand(2, generator=g, dtype=torch.float64) - 0.5) * size * 0.5
            s = size * (0.05 + 0.1 * torch.rand(1, generator=g, dtype=torch.float64))
            colour = torch.rand(3, 1, 1, generator=g, dtype=torch.float64)
            out[i] += colour * torch.exp(-((u - c[0]) ** 2 + (v - c[1]) ** 2) / (2 * s**2))
    return out.clamp(0, 1).float()
