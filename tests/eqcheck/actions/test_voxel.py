"""VoxelRotation: the 24 (48) cube symmetries permute voxels exactly and compose as the group;
other rotations interpolate; interpolation agrees with the permutation at exact elements."""

import doctest

import pytest
import torch

import eqcheck.actions.voxel
from eqcheck.actions import VoxelRotation
from eqcheck.errors import InvalidArgument, ShapeMismatch
from eqcheck.groups import O3, SO2, SO3, Octahedral


def test_doctest():
    r = doctest.testmod(eqcheck.actions.voxel)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("G", [Octahedral(), Octahedral(reflections=True)], ids=str)
def test_cube_symmetries_are_an_exact_action(G):
    act = VoxelRotation(G)
    assert act.always_exact and len(act.exact_elements()) == G.order
    x = torch.randn(1, 2, 4, 4, 4, dtype=torch.float64)
    els = G.elements()
    for g in els[::5]:
        for h in els[::7]:
            # exact by construction: rot90 and flips move pixels, no arithmetic
            assert torch.equal(act(g, act(h, x)), act(g * h, x))
    outs = {tuple(act(g, x).reshape(-1)[:20].tolist()) for g in els}
    assert len(outs) == G.order  # distinct elements act differently


def test_so3_exact_and_approximate_elements():
    act = VoxelRotation(SO3())
    assert len(act.exact_elements()) == 10  # the identity and the quarter turns about x, y, z
    assert VoxelRotation(O3()).is_exact(O3().inversion())
    x = torch.rand(1, 1, 7, 7, 7, dtype=torch.float64)
    g = SO3().element(degrees=90, axis=(1, 0, 0))
    # trilinear resampling at an exact element reproduces the permutation
    assert (act._interpolate(g, act.array_matrix(g), x) - act(g, x)).abs().max() < 1e-12
    h = SO3().element(degrees=30, axis=(1, 1, 1))
    y = act(h, x)
    assert not act.is_exact(h) and y.shape == x.shape and (y - x).abs().max() > 0.05


def test_errors():
    with pytest.raises(InvalidArgument, match="3D rotations"):
        VoxelRotation(SO2())
    with pytest.raises(ShapeMismatch, match="cubic grid"):
        VoxelRotation(SO3()).validate(torch.zeros(1, 1, 4, 4, 5))
