"""Gated nonlinearity: equivariance, the gate layout, the initialisation gain, a negative control."""

from __future__ import annotations

import pytest
import torch
from emlp.reps import Scalar, V

from eqhand.nn import GatedNonlinearity, gate_gain

from ._support import GROUPS, TOL, equivariance_error, rotations


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("name", ["SO(2)", "SO(3)"])
def test_equivariant(name, dtype):
    gate = GatedNonlinearity((3 * V + V**2 + 2 * Scalar)(GROUPS[name]))
    assert gate.layout_in.counts[0] == 2 + 4  # two scalars and one gate per non-scalar copy
    x = torch.randn(7, gate.layout_in.size, dtype=dtype)
    assert equivariance_error(gate, x, gate.layout_in, gate.layout_out, rotations(name, 4)) < TOL[dtype]


def test_values():
    gate = GatedNonlinearity((V + Scalar)(GROUPS["SO(2)"]))
    # grouped input: [scalar, gate, vx, vy]; source output order of V + Scalar: [vx, vy, scalar]
    x = torch.tensor([[2.0, 0.0, 3.0, -4.0]])
    assert torch.allclose(gate(x), torch.tensor([[1.5, -2.0, 2.0 * torch.sigmoid(torch.tensor(2.0)).item()]]))


def test_negative_control_gate_from_a_vector_component_is_detected():
    gate = GatedNonlinearity((3 * V)(GROUPS["SO(3)"]))

    def broken(x):
        groups = gate.layout_in.to_groups(x)  # {rank: (N, d**r, m)}
        groups[0] = groups[1][:, :1, :]  # "gate" = first component of each vector: not invariant
        return gate.layout_out.from_groups(gate.forward_groups(groups), x.shape[:-1])

    x = torch.randn(7, gate.layout_in.size, dtype=torch.float64)
    assert equivariance_error(broken, x, gate.layout_in, gate.layout_out, rotations("SO(3)", 4)) > 1e-3


def test_gate_gain_restores_unit_second_moment():
    g = gate_gain()
    z = torch.randn(400_000, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    v = torch.randn(400_000, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    assert abs((torch.sigmoid(g * z) * g * v).square().mean().item() - 1.0) < 0.01
