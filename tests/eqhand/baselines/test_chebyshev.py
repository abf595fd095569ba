"""Chebyshev graph convolution: the recurrence equals T_k of the rescaled Laplacian, the spectrum
lies in [-1, 1], filters are (K - 1)-hop local and commute with vertex relabelling."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from eqhand.baselines.chebyshev import ChebConv, chebyshev_laplacian, mesh_edges
from eqhand.hand.template import template


def grid_faces(n: int) -> np.ndarray:
    """A triangulated n x n grid (vertex r * n + c)."""
    f = []
    for r in range(n - 1):
        for c in range(n - 1):
            a, b, d, e = r * n + c, r * n + c + 1, (r + 1) * n + c, (r + 1) * n + c + 1
            f += [(a, b, e), (a, e, d)]
    return np.array(f, dtype=np.int64)


FACES, N = grid_faces(5), 25


def test_spectrum_is_rescaled_to_minus_one_one():
    lap = chebyshev_laplacian(FACES, N, dtype=torch.float64).to_dense()
    eig = torch.linalg.eigvalsh(lap)
    assert torch.allclose(lap, lap.T) and eig.min() >= -1 - 1e-12 and abs(eig.max() - 1) < 1e-12


def test_matches_the_templates_own_scaled_laplacian():
    t = template()
    ours = chebyshev_laplacian(t.faces, t.n_vertices, dtype=torch.float64).to_dense().numpy()
    assert np.abs(ours - t.scaled_laplacian(dense=True)).max() < 1e-12


def test_recurrence_equals_chebyshev_polynomials_of_the_laplacian():
    torch.manual_seed(0)
    lap = chebyshev_laplacian(FACES, N, dtype=torch.float64)
    conv = ChebConv(2, 3, K=4).double()
    x = torch.randn(2, N, 2, dtype=torch.float64)
    evals, evecs = np.linalg.eigh(lap.to_dense().numpy())
    expected = conv.bias.detach().numpy().copy()
    expected = np.broadcast_to(expected, (2, N, 3)).copy()
    for k in range(4):
        tk = evecs @ np.diag(np.polynomial.chebyshev.chebval(evals, [0] * k + [1])) @ evecs.T
        expected += np.einsum("nm,bmf,fo->bno", tk, x.numpy(), conv.weight[k].detach().numpy())
    assert np.abs(conv(x, lap).detach().numpy() - expected).max() < 1e-12
    assert torch.allclose(conv(x, lap), conv(x, lap.to_dense()), atol=1e-12)


def test_locality_k_minus_one_hops_and_relabelling():
    lap = chebyshev_laplacian(FACES, N, dtype=torch.float64)
    conv = ChebConv(1, 1, K=3, bias=False).double()
    delta = torch.zeros(1, N, 1, dtype=torch.float64)
    delta[0, 12, 0] = 1.0  # the centre of the grid
    reached = (conv(delta, lap)[0, :, 0].abs() > 0).nonzero().flatten().tolist()
    rows, cols = np.divmod(np.array(reached), 5)
    assert max(np.abs(rows - 2).max(), np.abs(cols - 2).max()) == 2  # 2 hops on this grid, no further
    perm = torch.randperm(N, generator=torch.Generator().manual_seed(1))
    inv = torch.argsort(perm)
    relabelled = inv[torch.as_tensor(FACES)]  # vertex perm[i] of the old mesh is vertex i of the new
    lap2 = chebyshev_laplacian(relabelled, N, dtype=torch.float64)
    x = torch.randn(2, N, 1, dtype=torch.float64)
    assert torch.allclose(conv(x[:, perm], lap2), conv(x, lap)[:, perm], atol=1e-12)


def test_bad_input():
    with pytest.raises(ValueError, match=r"faces \(F, 3\)"):
        mesh_edges(np.zeros((4, 2), dtype=np.int64), 4)
    with pytest.raises(ValueError, match="must lie in"):
        mesh_edges(np.array([[0, 1, 9]]), 4)
    with pytest.raises(ValueError, match="node features"):
        ChebConv(2, 3)(torch.zeros(1, N, 3), chebyshev_laplacian(FACES, N))
    with pytest.raises(ValueError, match="K"):
        ChebConv(1, 1, K=0)
