"""D_N and O(2): axioms, escnn's element order, reflections, embeddings, parametrisations."""

import doctest
import math
import pickle

import pytest
import torch

import eqcheck.groups.dihedral
import eqcheck.groups.o2
from eqcheck.errors import InvalidArgument
from eqcheck.groups import O2, O3, SO2, C, D

from .axioms import check_axioms


@pytest.mark.parametrize("mod", [eqcheck.groups.dihedral, eqcheck.groups.o2])
def test_doctests(mod):
    r = doctest.testmod(mod)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("G", [D(1), D(4), D(8), O2()], ids=str)
def test_axioms(G):
    check_axioms(G)


def test_elements_order_and_reflections():
    G = D(4)
    els = G.elements()
    assert len(els) == 8 == G.order and els[0].is_identity
    assert [g.parity for g in els] == [1] * 4 + [-1] * 4
    F = torch.diag(torch.tensor([-1.0, 1.0], dtype=torch.float64))
    assert torch.equal(els[4].matrix, F)  # the left-right mirror x -> -x
    for g in els[4:]:
        assert (g * g).is_identity and torch.allclose(g.matrix @ g.matrix, torch.eye(2, dtype=torch.float64))
    # F R(t) F = R(-t): reflecting conjugates a rotation to its inverse
    r, f = G.element(index=1), els[4]
    assert f * r * f == r.inverse()
    assert len({g.label for g in els}) == 8


def test_parametrisations_and_errors():
    G = D(8)
    assert G.element(degrees=90, flip=True) == G.element(index=2, flip=True)
    g = G.element(index=3, flip=True)
    assert G.element(matrix=g.matrix) == g
    assert O2().element(matrix=O2().element(degrees=33, flip=True).matrix).label == "O(2) (flip, then 33°)"
    with pytest.raises(InvalidArgument, match="multiple of 360/8"):
        G.element(degrees=10)
    with pytest.raises(InvalidArgument, match="orthogonal"):
        G.element(matrix=[[2.0, 0.0], [0.0, 1.0]])
    assert G.element(index=3, flip=True).radians is None and G.element(index=2).radians == math.pi / 2


def test_embeddings():
    assert D(8).coerce(C(8).element(index=3)) == D(8).element(index=3)
    assert D(8).coerce(D(4).element(index=1, flip=True)) == D(8).element(index=2, flip=True)
    o = O2().coerce(D(8).element(index=2, flip=True))
    assert torch.allclose(o.matrix, D(8).element(index=2, flip=True).matrix)
    assert O2().coerce(SO2().element(degrees=30)).parity == 1
    m3 = O3().coerce(D(4).element(index=1, flip=True))
    assert m3.parity == -1 and torch.allclose(m3.matrix[:2, :2], D(4).element(index=1, flip=True).matrix)
    assert D(4).embeds_into(D(8)) and D(4).embeds_into(O2()) and not D(8).embeds_into(D(4))
    with pytest.raises(InvalidArgument):
        D(4).coerce(C(8).element(index=1))


def test_sampling_is_uniform_and_seeded():
    s = D(4).sample(4000, generator=0)
    assert s == D(4).sample(4000, generator=0)
    counts = torch.bincount(torch.tensor([g.key[0] + 4 * g.key[1] for g in s]), minlength=8).double()
    assert (counts / 4000 - 1 / 8).abs().max() < 0.03
    flips = sum(g.parity < 0 for g in O2().sample(2000, generator=1)) / 2000
    assert abs(flips - 0.5) < 0.05
    assert D(4) == pickle.loads(pickle.dumps(D(4))) and O2() == pickle.loads(pickle.dumps(O2()))
