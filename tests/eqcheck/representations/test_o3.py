"""O(3) irreps with parity: vectors flip under the inversion, pseudo-vectors do not."""

import doctest

import pytest
import torch

import eqcheck.representations.o3
from eqcheck.groups import O3
from eqcheck.representations import irrep, vector


def test_doctest():
    r = doctest.testmod(eqcheck.representations.o3)
    assert r.attempted > 0 and r.failed == 0


def test_vector_pseudovector_and_cross_product():
    G = O3()
    g = G.element(degrees=70, axis=(1, 2, 0.5), parity=-1)
    # exact by construction: D_1(R) is R itself (wigner_d copies it) and the parity only flips signs
    assert torch.equal(irrep(G, 1)(g), vector(G)(g)) and irrep(G, 1).name == "1o"
    R = G.rotation_part(g).matrix
    assert torch.allclose(irrep(G, 1, 1)(g), R)  # 1e: the inversion acts trivially
    a, b = torch.randn(3, dtype=torch.float64), torch.randn(3, dtype=torch.float64)
    M = g.matrix
    # (M a) x (M b) = det(M) M (a x b): a cross product of vectors is a pseudo-vector (1e)
    assert torch.allclose(torch.cross(M @ a, M @ b, dim=0), irrep(G, 1, 1)(g) @ torch.cross(a, b, dim=0), atol=1e-12)
    assert irrep(G, 0, -1)(G.inversion()).item() == pytest.approx(-1.0, abs=1e-15)
    # D_2 comes from a least-squares fit of the harmonics (computed, not exact): 5.000000000000001 on
    # an AMD EPYC, 5.0 on an Intel Xeon; the identity holds to float64 rounding
    assert irrep(G, 2, 1)(G.inversion()).trace().item() == pytest.approx(5, abs=1e-12)
