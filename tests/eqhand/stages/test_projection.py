"""Projection3D (SO(2), rho_1 -> rho_1 + rho_0 as 3D points): equivariance through eqcheck with the
declared emlp reps (SO(2) samples and the C8 elements), the z axis invariant, negative controls,
shapes and errors, the paper-size parameter counts against Table 3."""

from __future__ import annotations

import copy
import math

import pytest
import torch

from eqcheck import check_equivariance
from eqcheck.actions import RepAction
from eqcheck.groups import SO2, C
from eqhand.nn import count_parameters
from eqhand.stages.projection import Projection3D

TOL = {torch.float64: dict(atol=1e-12, rtol=1e-10), torch.float32: dict(atol=1e-6, rtol=1e-5)}


def actions(proj, group=None):
    return (
        RepAction(proj.in_rep, shape=(proj.in_vectors, 2), group=group),
        RepAction(proj.out_rep, shape=(proj.out_points, 3), group=group),
    )


def small(dtype=torch.float64):
    torch.manual_seed(0)
    proj = Projection3D(5, 7, hidden=6, num_layers=2)
    with torch.no_grad():  # non-zero biases (scalars and gates), so they are part of the check
        for name, p in proj.named_parameters():
            if "biases" in name:
                p.normal_()
    return proj.to(dtype)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_equivariant_under_so2_and_c8(dtype):
    proj = small(dtype)
    x = torch.randn(4, 5, 2, dtype=dtype)
    for group in (SO2(), C(8)):
        res = check_equivariance(proj, x, *actions(proj, group), seed=0, record=False, **TOL[dtype])
        assert res.passed, res.reason or res.worst


def test_the_law_by_hand():
    """P(x R(theta)^T) = P(x) Rz(theta)^T: (x, y) rotate, z is unchanged."""
    proj = small()
    x = torch.randn(3, 5, 2, dtype=torch.float64)
    theta = 0.7
    c, s = math.cos(theta), math.sin(theta)
    r2 = torch.tensor([[c, -s], [s, c]], dtype=torch.float64)
    rz = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    with torch.no_grad():
        y, y_rot = proj(x), proj(x @ r2.T)
    assert (y_rot - y @ rz.T).abs().max() < 1e-12
    assert (y_rot[..., 2] - y[..., 2]).abs().max() < 1e-12
    assert y[..., 2].abs().max() > 1e-3  # z is not trivially zero


def test_negative_controls_are_detected():
    proj = small()
    x = torch.randn(4, 5, 2, dtype=torch.float64)
    in_a, out_a = actions(proj)
    # the authors' normalisation moved the rotation axis: an (x, y) offset of the output origin
    shifted = lambda t: proj(t) + torch.tensor([0.05, 0.0, 0.0], dtype=t.dtype)  # noqa: E731
    res = check_equivariance(shifted, x, in_a, out_a, seed=0, record=False, **TOL[torch.float64])
    assert res.status == "failed" and res.worst.rel_max > 1e-4
    # a perturbed basis of the first layer
    bad = copy.deepcopy(proj)
    lin = bad.emlp.network[0].linear
    basis = lin._bases.master("1>1")
    lin._set_basis(1, 1, (basis + 1e-3 * torch.randn_like(basis)).numpy())
    res = check_equivariance(bad, x, in_a, out_a, seed=0, record=False, **TOL[torch.float64])
    assert res.status == "failed" and res.worst.rel_max > 1e3 * TOL[torch.float64]["rtol"]


def test_shapes_and_errors():
    proj = Projection3D(5, 7, hidden=6)
    assert proj(torch.randn(2, 5, 2)).shape == (2, 7, 3)
    assert proj.in_rep.dim == 10 and proj.out_rep.dim == 21
    with pytest.raises(ValueError, match=r"Projection3D expected an input of shape \(B, 5, 2\), got \(8, 4, 2\)"):
        proj(torch.randn(8, 4, 2))
    with pytest.raises(ValueError, match=r"add a batch axis"):
        proj(torch.randn(5, 2))
    with pytest.raises(TypeError, match="expected dtype torch.float32"):
        proj(torch.randn(2, 5, 2, dtype=torch.float64))
    with pytest.raises(ValueError, match="hidden to be an int >= 1"):
        Projection3D(5, 7, hidden=0)


def test_paper_size_counts_match_table3():
    """The authors' reshaper EMLP(256V -> 318V + 318, SO(2), ch=512V, 2 layers): Table 3 gives
    1.11 M parameters; that is the free dimension of its linear layers."""
    count = count_parameters(Projection3D(256, 318, hidden=512, num_layers=2))
    assert round(count.free_linear / 1e6, 2) == 1.11
    assert count.stored == count.free > count.free_linear
    assert round(count.dense_emlp / 1e6, 2) == 5.44  # what emlp.nn.pytorch stores (issue 3: 5.44 M)
