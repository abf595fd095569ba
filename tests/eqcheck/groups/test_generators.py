"""Generating sets, the subgroup a set of elements generates, coverage kinds and samples that meet
both cosets (issue 18: every check covers the group)."""

from __future__ import annotations

import pytest

from eqcheck.groups import C, D, E, O2, O3, S, SO2, SO3, DirectProduct, Octahedral
from eqcheck.groups.generators import closure

FINITE = [C(1), C(8), D(1), D(6), S(2), S(5), Octahedral(), Octahedral(True), DirectProduct(C(4), S(3))]


@pytest.mark.parametrize("G", FINITE, ids=lambda G: G.name)
def test_the_generators_generate_the_group(G):
    assert len(closure(G, G.generators())) == G.order
    assert closure(G, []) == {G.identity().key}


def test_the_named_generators():
    assert [g.label for g in C(8).generators()] == ["C8[1] (45°)"]
    assert [g.parity for g in D(8).generators()] == [1, -1]
    assert [g.label for g in S(6).generators()] == ["S6 (0 1)", "S6 (0 1 2 3 4 5)"]


def test_a_subgroup_is_not_the_group():
    assert len(closure(C(8), [C(8).element(index=2)])) == 4
    assert len(closure(D(4), D(4).elements()[:4])) == 4  # the rotations only
    assert len(closure(S(4), [S(4).element(cycles=[(0, 1)])])) == 2
    assert closure(S(7), S(7).generators(), limit=100) is None  # past the limit: not built


@pytest.mark.parametrize("G", [O3(), O2(), D(8)], ids=lambda G: G.name)
@pytest.mark.parametrize("n", [2, 3, 8])
def test_samples_meet_both_cosets(G, n):
    for seed in range(5):
        parities = [g.parity for g in G.sample(n, generator=seed)]
        assert parities.count(-1) in (n // 2, n // 2 + 1) and parities.count(1) >= n // 2


def test_o3_defaults_hold_the_inversion_and_both_cosets():
    specials = O3().special_elements()
    assert O3().inversion() in specials and {g.parity for g in specials} == {1, -1}


def _covered(G, elements):
    return {words: any(pred(g) for g in elements) for words, pred in G.coverage_kinds()}


def test_coverage_kinds_of_the_continuous_groups():
    quarter = SO2().special_elements()
    assert not any(_covered(SO2(), quarter).values())  # the quarter turns generate only C4
    assert all(_covered(SO2(), SO2().sample(1, generator=0)).values())
    rot = _covered(O3(), [O3().coerce(g) for g in SO3().sample(3, generator=0)])  # rotations only
    assert rot["a rotation (parity +1) other than the identity"]
    assert not rot["an improper element (parity -1, the inversion's coset)"]
    assert all(_covered(O3(), O3().sample(2, generator=0)).values())
    cube = _covered(SO3(), SO3().special_elements())
    assert cube == {"a rotation outside the cube's 24 rotations": False}
    G = E(3)
    motions = _covered(G, [G.element(translation=(1.0, 0.0, 0.0))])
    assert motions["a pure translation"] and not motions["a motion that rotates (its linear part is not the identity)"]
    assert all(_covered(O2(), O2().sample(2, generator=1)).values())
