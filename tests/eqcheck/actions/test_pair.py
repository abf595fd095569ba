"""Pair, Trivial and ImageToMesh: tuples, invariance, and the end-to-end image-to-mesh law."""

import doctest

import pytest
import torch

import eqcheck.actions.image_to_mesh
import eqcheck.actions.pair
import eqcheck.actions.trivial
from eqcheck.actions import ImageRotation, ImageToMesh, Pair, PointsRotation, RepAction, Trivial
from eqcheck.errors import InvalidArgument, ShapeMismatch
from eqcheck.groups import SO2, SO3, C
from eqcheck.representations import vector


@pytest.mark.parametrize("mod", [eqcheck.actions.pair, eqcheck.actions.trivial, eqcheck.actions.image_to_mesh])
def test_doctests(mod):
    result = doctest.testmod(mod)
    assert result.attempted > 0 and result.failed == 0


def test_pair_acts_componentwise():
    G = C(8)
    pair = Pair(ImageRotation(G, mask="circle"), PointsRotation(G))
    img, pts = torch.rand(1, 3, 9, 9), torch.randn(4, 3)
    g = G.element(index=2)
    out = pair(g, (img, pts))
    assert isinstance(out, tuple) and len(out) == 2
    # exact by construction: the same operations on the same values in one process
    assert torch.equal(out[0], pair.actions[0](g, img)) and torch.equal(out[1], pair.actions[1](g, pts))
    assert pair.is_exact(g) and not pair.is_exact(G.element(index=1)) and not pair.always_exact
    masked = pair.mask((img, pts))
    # exact by construction: the same operations on the same values in one process
    assert torch.equal(masked[0], pair.actions[0].mask(img)) and masked[1] is pts
    assert [e.index for e in pair.exact_elements()] == [0, 2, 4, 6]
    three = Pair(PointsRotation(SO3()), RepAction(vector(SO3())), Trivial(SO3()))
    assert three.always_exact and len(three(SO3().identity(), (pts, pts, "label"))) == 3


def test_pair_validation():
    pair = Pair(ImageRotation(C(8)), PointsRotation(C(8)))
    with pytest.raises(InvalidArgument, match="expected a tuple of 2 items, got Tensor"):
        pair.validate(torch.zeros(3, 3))
    with pytest.raises(ShapeMismatch, match="expected a tuple of 2 items, got 3"):
        pair.validate((1, 2, 3))
    with pytest.raises(ShapeMismatch, match="square image"):
        pair.validate((torch.zeros(1, 4, 5), torch.zeros(2, 3)))
    with pytest.raises(InvalidArgument, match="all actions must share one group"):
        Pair(ImageRotation(C(4)), PointsRotation(SO3()))
    with pytest.raises(InvalidArgument, match="Pair argument 1 must be an Action or a representation's text"):
        Pair(ImageRotation(C(4)), "points")


def test_trivial_is_invariance():
    act = Trivial(SO2())
    x = torch.randn(3)
    assert act(SO2().element(degrees=33), x) is x and act.is_exact(SO2().element(degrees=33)) and act.always_exact
    assert act(C(8).element(index=1), (x, x))[0] is x  # C8 embeds into SO(2)


def test_image_to_mesh_is_the_conventions_pair():
    law = ImageToMesh(C(8), mask="circle")
    g = C(8).element(index=2)
    img, verts = torch.rand(2, 3, 9, 9), torch.randn(2, 954, 3)
    out_img, out_verts = law(g, (img, verts))
    # exact by construction: rot90 and a 0/1 mask
    assert torch.equal(out_img, torch.rot90(img, 1, dims=(-2, -1)) * law.image.mask(torch.ones(9, 9)))
    Rz_minus = torch.tensor([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # Rz(-90 degrees)
    assert torch.allclose(out_verts, verts @ Rz_minus.T, atol=1e-6)
    assert law.is_exact(g) and not law.is_exact(C(8).element(index=1))
    assert law.image.is_exact(g) and law.points.always_exact
    with pytest.raises(InvalidArgument, match="group must be C\\(N\\) or SO2\\(\\)"):
        ImageToMesh(SO3())
