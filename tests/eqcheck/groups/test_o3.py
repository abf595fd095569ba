"""O(3): parity, the inversion, rotoreflections, Haar sampling and embeddings."""

import doctest

import pytest
import torch

import eqcheck.groups.o3
from eqcheck.errors import InvalidArgument
from eqcheck.groups import O3, SO3, C

from .axioms import check_axioms


def test_doctest():
    r = doctest.testmod(eqcheck.groups.o3)
    assert r.attempted > 0 and r.failed == 0


def test_axioms():
    check_axioms(O3())


def test_inversion_is_central_and_parity_is_det():
    G = O3()
    inv = G.inversion()
    # exact by construction: the inversion's matrix is built as -I
    assert torch.equal(inv.matrix, -torch.eye(3, dtype=torch.float64)) and (inv * inv).is_identity
    for g in G.sample(20, generator=0):
        assert inv * g == g * inv
        assert g.parity == round(torch.linalg.det(g.matrix).item())


def test_matrix_round_trip_and_errors():
    G = O3()
    for g in G.sample(10, generator=3):
        assert torch.allclose(G.element(matrix=g.matrix).matrix, g.matrix, atol=1e-12)
    mirror = torch.diag(torch.tensor([1.0, 1.0, -1.0], dtype=torch.float64))
    assert G.element(matrix=mirror).parity == -1
    with pytest.raises(InvalidArgument, match="orthogonal"):
        G.element(matrix=2 * torch.eye(3))
    with pytest.raises(InvalidArgument, match="parity"):
        G.element(degrees=90, parity=0)


def test_sampling_mixes_parities_and_embeddings():
    s = O3().sample(2000, generator=1)
    assert abs(sum(g.parity < 0 for g in s) / 2000 - 0.5) < 0.05
    r = SO3().element(degrees=30, axis=(1, 2, 3))
    # exact by construction: a copy of the same matrix, nothing computed
    assert torch.equal(O3().coerce(r).matrix, r.matrix) and O3().coerce(r).parity == 1
    assert O3().coerce(C(4).element(index=1)).radians == pytest.approx(torch.pi / 2)
    assert O3().rotation_part(O3().element(degrees=90, parity=-1)).label == "SO(3) (90° about z)"
    assert len(O3().special_elements()) == 2 * len(SO3().special_elements())
