"""Strategies of the new groups: valid elements, shrinking to the identity, both branches drawn."""

import doctest

import pytest
from hypothesis import find, given, settings

import eqcheck.strategies.groups
from eqcheck.groups import O2, O3, SO3, D, DirectProduct, E, S
from eqcheck.strategies import elements

GROUPS = [D(4), O2(), O3(), S(6), E(3, box=3.0), E(2, reflections=False), DirectProduct(SO3(), S(4))]


def test_doctest():
    r = doctest.testmod(eqcheck.strategies.groups)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("G", GROUPS, ids=str)
def test_shrinks_to_the_identity(G):
    assert find(elements(G), lambda g: True).is_identity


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
