"""The cube's symmetry groups: orders, exact group law, embeddings into SO(3) / O(3)."""

import doctest

import pytest
import torch

import eqcheck.groups.finite3d
from eqcheck.errors import InvalidArgument
from eqcheck.groups import O3, SO3, MatrixGroup, Octahedral, parse_group

from .axioms import check_axioms


def test_doctest():
    r = doctest.testmod(eqcheck.groups.finite3d)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("G", [Octahedral(), Octahedral(reflections=True)], ids=str)
def test_axioms_and_embedding(G):
    check_axioms(G)
    assert parse_group(G.name) == G
    for g in G.elements():
        assert torch.allclose(O3().coerce(g).matrix, g.matrix)
        assert G.coerce(O3().coerce(g)) == g
    assert Octahedral().embeds_into(SO3()) and not Octahedral(reflections=True).embeds_into(SO3())
    assert sum(g.parity < 0 for g in G.elements()) == (0 if G.order == 24 else 24)


def test_pickles_to_the_same_group():
    import pickle

    for G in (Octahedral(), Octahedral(reflections=True)):
        assert pickle.loads(pickle.dumps(G)) is G
    m = MatrixGroup("Klein", [torch.diag(torch.tensor(d, dtype=torch.float64)) for d in
                              ([1.0, 1, 1], [1.0, -1, -1], [-1.0, 1, -1], [-1.0, -1, 1])], "SO(3)")
    back = pickle.loads(pickle.dumps(m))
    # exact by construction: a copy of the same matrix, nothing computed
    assert back == m and back.order == 4 and torch.equal(back.elements()[3].matrix, m.elements()[3].matrix)


def test_not_a_group_is_refused():
    with pytest.raises(InvalidArgument, match="not a group"):
        MatrixGroup("bad", [torch.eye(3, dtype=torch.float64), SO3().element(degrees=90).matrix], "SO(3)")
    with pytest.raises(InvalidArgument, match="not one of the 24"):
        Octahedral().element(matrix=SO3().element(degrees=45).matrix)
