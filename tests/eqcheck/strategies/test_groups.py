"""Strategies of the new groups: valid elements, never the identity unless asked (then shrinking
to it), both branches drawn."""

import doctest

import pytest
from hypothesis import find, given, settings

import eqcheck.strategies.groups
from eqcheck.groups import O2, O3, SO3, D, DirectProduct, E, S
from eqcheck.strategies import elements, is_degenerate_element
from eqcheck.strategies.groups import _moves_nothing

GROUPS = [D(4), O2(), O3(), S(6), E(3, box=3.0), E(2, reflections=False), DirectProduct(SO3(), S(4))]


def test_doctest():
    r = doctest.testmod(eqcheck.strategies.groups)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("G", GROUPS, ids=str)
def test_shrinks_to_the_identity_only_when_asked(G):
    assert find(elements(G, identity=True), lambda g: True).is_identity
    simplest = find(elements(G), lambda g: True)
    assert simplest in G and not simplest.is_identity and not is_degenerate_element(simplest)


@pytest.mark.parametrize("G", GROUPS, ids=str)
def test_no_degenerate_element_is_drawn(G):
    """The identity, and composites of near-identity parts (an identity rotation with no shift, an
    SO(3) identity with parity +1, a product of identities), are never drawn by default."""

    @settings(max_examples=40, deadline=None, database=None)
    @given(elements(G))
    def draw(g):
        assert not g.is_identity and not is_degenerate_element(g) and not _moves_nothing(g), g

    draw()
    assert find(elements(G, identity=True), lambda g: g.is_identity).is_identity  # the control: asked, it is drawn


def test_single_element_groups_refuse_to_draw_without_the_identity():
    from eqcheck.errors import InvalidArgument
    from eqcheck.groups import C

    for G in (C(1), S(1)):
        with pytest.raises(InvalidArgument, match="no element but the identity; pass identity=True"):
            elements(G)
        assert find(elements(G, identity=True), lambda g: True).is_identity


@pytest.mark.parametrize("G", [D(4), O2(), O3(), E(3)], ids=str)
def test_draws_reflections_and_shrinks_to_one(G):
    g = find(elements(G), lambda g: g.parity < 0)
    assert g.parity < 0
    seen = set()

    @settings(max_examples=60, deadline=None)
    @given(elements(G))
    def collect(h):
        assert h in G
        seen.add(h.parity)
    collect()
    assert seen == {1, -1}


def test_translations_stay_in_the_box_and_permutations_are_valid():
    G = E(3, box=3.0)
    t = find(elements(G), lambda g: float(g.translation.abs().max()) > 1.5).translation
    assert 1.5 < float(t.abs().max()) <= 3.0
    p = find(elements(S(6)), lambda g: g.key[0] != 0)
    assert sorted(p.key) == list(range(6)) and len(S(6).cycles(p)) == 1
