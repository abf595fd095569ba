r"""Chebyshev graph convolution (Defferrard et al. 2016; the decoder of Ge et al. 2019).

On a graph with symmetric normalised Laplacian :math:`L = I - D^{-1/2} A D^{-1/2}` rescaled to
:math:`\tilde L = 2 L / \lambda_\max - I` (spectrum in [-1, 1]), a K-term Chebyshev filter is

.. math::

    y = \sum_{k=0}^{K-1} T_k(\tilde L)\, x\, W_k + b, \qquad
    T_0 x = x,\; T_1 x = \tilde L x,\; T_k x = 2 \tilde L\, T_{k-1} x - T_{k-2} x,

a polynomial of degree K - 1 in the Laplacian: each output vertex sees its (K - 1)-hop
neighbourhood (the locality bias the paper compares with an MLP). It commutes with relabelling
the vertices (graph isomorphisms) but has no rotation symmetry: it acts on coordinates as
features.

Shapes: ``x (B, N, in_channels) -> (B, N, out_channels)``; ``laplacian`` a sparse or dense
``(N, N)`` tensor (:func:`chebyshev_laplacian` builds it from mesh faces).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn
from ..errors import UsageError

__all__ = ["ChebConv", "chebyshev_laplacian", "mesh_edges"]


def mesh_edges(faces: torch.Tensor | np.ndarray, num_vertices: int) -> np.ndarray:
    """The undirected edges ``(E, 2)`` (i < j, unique, sorted) of a triangle mesh ``faces (F, 3)``."""
    f = np.asarray(faces.cpu() if isinstance(faces, torch.Tensor) else faces)
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"expected integer triangle faces (F, 3), got shape {f.shape} and dtype {f.dtype}")
    if f.size and (f.min() < 0 or f.max() >= num_vertices):
        raise ValueError(
            f"face indices must lie in [0, {num_vertices}), got [{f.min()}, {f.max()}]; "
            f"num_vertices must match the mesh"
        )
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.sort(e, axis=1)
    e = e[e[:, 0] != e[:, 1]]
    return np.unique(e, axis=0)


def chebyshev_laplacian(faces: torch.Tensor | np.ndarray, num_vertices: int, *, dtype=torch.float32) -> torch.Tensor:
    """The rescaled Laplacian ``2 L / lambda_max - I`` of the mesh graph, a sparse COO ``(N, N)`` tensor.

    ``L = I - D^{-1/2} A D^{-1/2}`` (isolated vertices get ``L_ii = 1``); ``lambda_max`` is computed
    exactly (dense symmetric eigensolver, float64), so the result is deterministic.
    """
    edges = mesh_edges(faces, num_vertices)
    n = num_vertices
    a = np.zeros((n, n))
    a[edges[:, 0], edges[:, 1]] = 1.0
    a[edges[:, 1], edges[:, 0]] = 1.0
    deg = a.sum(1)
    inv_sqrt = np.where(deg > 0, 1.0 / np.sqrt(np.maximum(deg, 1e-300)), 0.0)
    lap = np.eye(n) - inv_sqrt[:, None] * a * inv_sqrt[None, :]
    lmax = float(np.linalg.eigvalsh(lap)[-1])
    scaled = 2.0 * lap / lmax - np.eye(n)
    return torch.tensor(scaled, dtype=dtype).to_sparse_coo().coalesce()


def _matmul(lap: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``lap (N, N) @ x (B, N, F) -> (B, N, F)`` (sparse or dense ``lap``).

    A sparse product runs outside autocast, in ``lap``'s dtype: under bf16 autocast torch casts the
    dense factor of ``torch.sparse.mm`` to bf16 but its backward then fails on the float32 sparse one.
    """
    b, n, f = x.shape
    flat = x.transpose(0, 1).reshape(n, b * f)
    if lap.is_sparse:
        with torch.autocast(x.device.type, enabled=False):
            out = torch.sparse.mm(lap, flat.to(lap.dtype))
    else:
        out = lap @ flat
    return out.reshape(n, b, f).transpose(0, 1)


class ChebConv(nn.Module):
    """``y = sum_k T_k(L~) x W_k + b`` with ``K`` Chebyshev terms (see the module docstring).

    Parameters: ``weight (K, in_channels, out_channels)`` and ``bias (out_channels,)``:
    ``K * in * out + out`` in all.
    """

    def __init__(self, in_channels: int, out_channels: int, K: int = 3, *, bias: bool = True) -> None:
        super().__init__()
        if K < 1:
            raise UsageError(f"`K` (Chebyshev terms) must be >= 1, got {K}")
        self.in_channels, self.out_channels, self.K = in_channels, out_channels, K
        bound = 1.0 / math.sqrt(K * in_channels)
        self.weight = nn.Parameter(torch.empty(K, in_channels, out_channels).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.zeros(out_channels)) if bias else None

    def forward(self, x: torch.Tensor, laplacian: torch.Tensor) -> torch.Tensor:
        if x.dim() != 3 or x.shape[-1] != self.in_channels or x.shape[1] != laplacian.shape[0]:
            raise ValueError(
                f"expected node features (B, {laplacian.shape[0]}, {self.in_channels}), got {tuple(x.shape)}"
            )
        if torch.is_autocast_enabled(x.device.type) and x.dtype != laplacian.dtype:
            x = x.to(laplacian.dtype)  # the recurrence stays in L's dtype (see _matmul)
        lap = laplacian.to(x.dtype)
        terms = [x]  # T_0 x, T_1 x, ... by the three-term recurrence
        if self.K > 1:
            terms.append(_matmul(lap, x))
        while len(terms) < self.K:
            terms.append(2 * _matmul(lap, terms[-1]) - terms[-2])
        out = torch.einsum("kbnf,kfo->bno", torch.stack(terms), self.weight)
        return out if self.bias is None else out + self.bias

    def extra_repr(self) -> str:
        return f"{self.in_channels}, {self.out_channels}, K={self.K}"
