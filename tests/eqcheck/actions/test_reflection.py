"""ImageReflection: exact on the grid for flips and quarter turns, an action of D_N / O(2)."""

import doctest

import pytest
import torch
from hypothesis import given, settings

import eqcheck.actions.reflection
from eqcheck.actions import ImageReflection
from eqcheck.errors import InvalidArgument
from eqcheck.groups import O2, SO2, D
from eqcheck.strategies import elements


def test_doctest():
    r = doctest.testmod(eqcheck.actions.reflection)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("S", [5, 6])
def test_is_an_exact_action_of_d4(S):
    act = ImageReflection(D(4))
    x = torch.randn(2, 3, S, S, dtype=torch.float64)
    assert len(act.exact_elements()) == 8
    for g in D(4).elements():
        for h in D(4).elements():
            # exact by construction: rot90 and flips move pixels, no arithmetic
            assert torch.equal(act(g, act(h, x)), act(g * h, x))
    f = D(4).element(index=0, flip=True)
    assert torch.equal(act(f, x), x.flip(-1))  # left-right: x -> -x


def test_interpolated_elements_and_o2():
    act = ImageReflection(D(8))
    assert [act.is_exact(g) for g in D(8).elements()].count(True) == 8
    o = ImageReflection(O2(), mask="circle")
    x = torch.rand(1, 1, 9, 9, dtype=torch.float64)
    g = O2().element(degrees=90, flip=True)
    # exact by construction: rot90 and flips move pixels, no arithmetic
    assert o.is_exact(g) and torch.equal(o(g, x), torch.rot90(o.mask(x).flip(-1), 1, dims=(-2, -1)))
    assert not o.is_exact(O2().element(degrees=30, flip=True))
    with pytest.raises(InvalidArgument, match="For rotations only use ImageRotation"):
        ImageReflection(SO2())


@settings(max_examples=20, deadline=None)
@given(elements(D(4)), elements(D(4)))
def test_flip_conjugates_rotation_to_its_inverse_on_images(g, h):
    act = ImageReflection(D(4))
    x = torch.arange(25.0).reshape(1, 1, 5, 5)
    # exact by construction: rot90 and flips move pixels, no arithmetic
    assert torch.equal(act(g, act(h, x)), act(g * h, x))
