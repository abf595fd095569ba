"""EMLP's bilinear layer: coefficient count equals emlp's bilinear_weights, equivariance in float64
and float32, a negative control, state dict round trip, O(1) outputs."""

from __future__ import annotations

import pytest
import torch
from emlp.reps import Scalar, V

from eqhand.nn import EquivariantBilinear, emlp_bilinear_dim, gated

from ._support import GROUPS, TOL, equivariance_error, rotations


def rep(name):
    return gated((4 * V + 2 * V**2 + 3 * Scalar)(GROUPS[name]))


@pytest.mark.parametrize("name", ["SO(2)", "SO(3)"])
def test_coefficient_count_equals_emlp(name):
    layer = EquivariantBilinear(rep(name))
    assert layer.free_dim == emlp_bilinear_dim(rep(name)) == sum(p.numel() for p in layer.parameters())
    assert layer.free_dim > 0


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("name", ["SO(2)", "SO(3)"])
def test_equivariant(name, dtype):
    layer = EquivariantBilinear(rep(name), generator=torch.Generator().manual_seed(0)).to(dtype)
    x = torch.randn(5, layer.layout_in.size, dtype=dtype)
    assert layer(x).abs().max() > 0
    assert equivariance_error(layer, x, layer.layout_in, layer.layout_out, rotations(name, 4)) < TOL[dtype]


def test_negative_control_wrong_component_order_is_detected():
    """A layer that reads its vector copies with two components swapped is not equivariant."""
    layer = EquivariantBilinear(rep("SO(3)")).double()
    lay = layer.layout_in

    def broken(x):
        groups = lay.to_groups(x)  # {rank: (N, d**r, m)}
        groups[1] = groups[1][:, [1, 0, 2], :]
        return layer.layout_out.from_groups(layer.forward_groups(groups), x.shape[:-1])

    x = torch.randn(5, lay.size, dtype=torch.float64)
    assert equivariance_error(broken, x, lay, layer.layout_out, rotations("SO(3)", 4)) > 1e-3


def test_state_dict_round_trip_and_weight_layout():
    a = EquivariantBilinear(rep("SO(3)"), generator=torch.Generator().manual_seed(1))
    b = EquivariantBilinear(rep("SO(3)"), generator=torch.Generator().manual_seed(2))
    assert sorted(a.state_dict()) == ["weights.to0", "weights.to1", "weights.to2"]
    x = torch.randn(3, a.layout_in.size)
    assert not torch.equal(a(x), b(x))
    b.load_state_dict(a.state_dict())
    assert torch.equal(a(x), b(x))  # exact by construction: the same operations on the same values in one process


def test_output_stays_order_one_for_wide_inputs():
    layer = EquivariantBilinear(gated((300 * V + 10 * V**2)(GROUPS["SO(3)"])))
    x = torch.randn(64, layer.layout_in.size)
    with torch.no_grad():
        second_moment = (layer(x) / layer.scale).square().mean().item()
    assert 0.2 < second_moment < 5.0
