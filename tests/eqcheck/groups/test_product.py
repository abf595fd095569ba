"""Direct products: componentwise law, block matrices, listing, factor embeddings and projections."""

import doctest

import pytest
import torch

import eqcheck.groups.names
import eqcheck.groups.product
from eqcheck.errors import InvalidArgument
from eqcheck.groups import C, D, DirectProduct, E, O3, S, SO3, parse_group

from .axioms import check_axioms


@pytest.mark.parametrize("mod", [eqcheck.groups.product, eqcheck.groups.names])
def test_doctests(mod):
    r = doctest.testmod(mod)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("G", [DirectProduct(SO3(), S(4)), DirectProduct(C(4), S(3)), DirectProduct(O3(), S(3))], ids=str)
def test_axioms(G):
    check_axioms(G)


def test_finite_listing_and_projection():
    G = DirectProduct(C(4), S(3))
    els = G.elements()
    assert len(els) == 24 == G.order and els[0].is_identity
    g = els[7]
    assert G.element(factors=(G.factor(g, 0), G.factor(g, 1))) == g
    assert G.coerce(S(3).element(perm=(1, 0, 2))) == G.element(factors=(C(4).identity(), S(3).element(perm=(1, 0, 2))))
    # exact by construction: the factors' matrices copied into blocks
    assert torch.equal(g.matrix, torch.block_diag(G.factor(g, 0).matrix, G.factor(g, 1).matrix))


def test_names_round_trip():
    for G in [C(8), D(4), S(5), SO3(), O3(), E(3), E(2, box=3.0, reflections=False), DirectProduct(SO3(), S(5)),
              DirectProduct(E(3), S(4))]:
        assert parse_group(G.name) == G
    with pytest.raises(InvalidArgument, match="unknown group name"):
        parse_group("Q8")
    with pytest.raises(InvalidArgument, match="at least two"):
        DirectProduct(SO3())
    assert DirectProduct(DirectProduct(C(2), C(3)), S(2)).factors == (C(2), C(3), S(2))
    assert D(4) != DirectProduct(C(4), C(2))
