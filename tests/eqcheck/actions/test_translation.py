"""Positions move under translations, vectors and forces do not; pseudo-vectors ignore the inversion."""

import doctest

import pytest
import torch
from hypothesis import given, settings

import eqcheck.actions.translation
from eqcheck.actions.translation import Positions, PseudoVectors, Vectors
from eqcheck.errors import InvalidArgument, ShapeMismatch
from eqcheck.groups import O3, SO3, E, S
from eqcheck.strategies import elements


def test_doctest():
    r = doctest.testmod(eqcheck.actions.translation)
    assert r.attempted > 0 and r.failed == 0


@settings(max_examples=25, deadline=None)
@given(elements(E(3)), elements(E(3)))
def test_actions_compose_and_differences_of_positions_are_vectors(g, h):
    x = torch.randn(4, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    for act in (Positions(E(3)), Vectors(E(3)), PseudoVectors(E(3))):
        assert torch.allclose(act(g, act(h, x)), act(g * h, x), atol=1e-11)
    P, V = Positions(E(3)), Vectors(E(3))
    assert torch.allclose(P(g, x)[1:] - P(g, x)[:1], V(g, x[1:] - x[:1]), atol=1e-11)


def test_cross_product_is_a_pseudo_vector():
    g = E(3).element(rotation=O3().element(degrees=50, axis=(1, 2, 3), parity=-1), translation=(1.0, 0.0, 0.0))
    a, b = torch.randn(5, 3, dtype=torch.float64), torch.randn(5, 3, dtype=torch.float64)
    V, W = Vectors(E(3)), PseudoVectors(E(3))
    assert torch.allclose(torch.cross(V(g, a), V(g, b), dim=-1), W(g, torch.cross(a, b, dim=-1)), atol=1e-12)
    assert not torch.allclose(torch.cross(V(g, a), V(g, b), dim=-1), V(g, torch.cross(a, b, dim=-1)), atol=1e-3)


def test_rotation_groups_and_errors():
    r = SO3().element(degrees=90)
    assert torch.allclose(Positions(SO3())(r, torch.tensor([[1.0, 0.0, 0.0]])), torch.tensor([[0.0, 1.0, 0.0]]), atol=1e-7)
    assert Positions(E(2)).dim == 2
    with pytest.raises(InvalidArgument, match="needs E\\(n\\)"):
        Positions(S(3))
    with pytest.raises(ShapeMismatch, match="\\(\\.\\.\\., n, 3\\)"):
        Positions(E(3)).validate(torch.zeros(3, 4))
