"""EquivariantLinear: equivariance (float64 and float32), free dimension equals emlp's, the dense
weight commutes with the representations, negative controls, initialisation, clear errors."""

from __future__ import annotations

import copy

import pytest
import torch
from emlp.groups import SO
from emlp.reps import Scalar, V

from eqhand.nn import EquivariantLinear, RepError, TensorLayout, emlp_linear_dim

from ._support import GROUPS, TOL, equivariance_error, rotations

MIXED = {  # the brief's small mixed reps: 3V + 2 -> 2V + V(x)V + 1, in permuted source orders
    "SO(2)": lambda G: ((3 * V + 2 * Scalar)(G), (2 * V + V**2 + Scalar)(G)),
    "SO(3)": lambda G: ((3 * V + 2 * Scalar)(G), (2 * V + V**2 + Scalar)(G)),
}


def make(name, dtype=torch.float64, seed=0):
    rin, rout = MIXED[name](GROUPS[name])
    layer = EquivariantLinear(rin, rout, generator=torch.Generator().manual_seed(seed))
    with torch.no_grad():  # a non-zero bias, so that the bias is checked too
        for p in layer.biases.values():
            p.normal_(generator=torch.Generator().manual_seed(seed + 1))
    return layer.to(dtype)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("name", ["SO(2)", "SO(3)"])
def test_equivariant(name, dtype):
    layer = make(name, dtype)
    x = torch.randn(6, layer.layout_in.size, dtype=dtype)
    assert equivariance_error(layer, x, layer.layout_in, layer.layout_out, rotations(name, 4)) < TOL[dtype]


@pytest.mark.parametrize("name", ["SO(2)", "SO(3)"])
def test_free_dimension_equals_emlp(name):
    layer = make(name)
    rin, rout = MIXED[name](GROUPS[name])
    assert layer.free_dim == emlp_linear_dim(rin, rout)
    assert layer.free_dim == sum(p.numel() for p in layer.parameters())
    no_bias = EquivariantLinear(rin, rout, bias=False)
    assert no_bias.free_dim == emlp_linear_dim(rin, rout, bias=False)


@pytest.mark.parametrize("name", ["SO(2)", "SO(3)"])
def test_dense_weight_commutes_and_matches_forward(name):
    layer = make(name)
    w, b = layer.dense_weight(), layer.dense_bias()
    x = torch.randn(5, layer.layout_in.size, dtype=torch.float64)
    assert torch.allclose(layer(x), x @ w.T + b, atol=1e-13)
    for g in rotations(name, 2, seed=3):
        rin, rout = layer.layout_in.rho(g), layer.layout_out.rho(g)
        assert (rout @ w - w @ rin).abs().max() < 1e-13
        assert (rout @ b - b).abs().max() < 1e-13


@pytest.mark.parametrize("name", ["SO(2)", "SO(3)"])
def test_negative_control_broken_basis_and_bias_are_detected(name):
    good = make(name)
    x = torch.randn(6, good.layout_in.size, dtype=torch.float64)
    mats = rotations(name, 4)
    # a V -> V block whose basis is perturbed by 1e-3
    bad = copy.deepcopy(good)
    basis = bad._bases.master("1>1").numpy()
    bad._set_basis(1, 1, basis + 1e-3 * torch.randn(basis.shape, dtype=torch.float64).numpy())
    assert equivariance_error(bad, x, good.layout_in, good.layout_out, mats) > 1e4 * TOL[torch.float64]
    # a bias on the vector outputs (which have no invariant part)
    bad = copy.deepcopy(good)
    offset = torch.zeros(good.layout_out.size, dtype=torch.float64)
    offset[0] = 0.1  # the first component of the first output vector
    assert equivariance_error(lambda t: bad(t) + offset, x, good.layout_in, good.layout_out, mats) > 1e-3


def test_initialisation_preserves_second_moment():
    G = SO(3)
    layer = EquivariantLinear((200 * V + 100 * Scalar + 20 * V**2)(G), (150 * V + 80 * Scalar + 10 * V**2)(G))
    x = torch.randn(512, layer.layout_in.size)
    with torch.no_grad():
        groups = layer.layout_out.split(layer(x))
    for rank, y in groups.items():
        assert 0.7 < y.square().mean().item() < 1.4, rank
    assert layer.dense_weight().dtype == torch.float32


def test_float64_copy_of_a_float32_layer_is_exact():
    """The bases are float64 masters, so going float32 -> float64 loses nothing."""
    layer = make("SO(3)", torch.float32)
    layer64 = copy.deepcopy(layer).to(torch.float64)
    x = torch.randn(4, layer.layout_in.size, dtype=torch.float64)
    assert equivariance_error(layer64, x, layer.layout_in, layer.layout_out, rotations("SO(3)", 3)) < 1e-12


def test_accepts_layouts_and_leading_axes():
    G = SO(2)
    layer = EquivariantLinear(TensorLayout.of(G, vectors=2), TensorLayout.of(G, vectors=3, scalars=1))
    assert layer(torch.randn(2, 5, 4)).shape == (2, 5, 7)
    assert "2V of SO(2) -> 1 + 3V of SO(2)" in repr(layer)


def test_errors_say_what_was_expected():
    G = SO(3)
    layer = EquivariantLinear((2 * V)(G), (2 * V + Scalar)(G))
    with pytest.raises(ValueError, match=r"expected an input of shape \(\.\.\., 6\), got \(4, 5\)"):
        layer(torch.zeros(4, 5))
    with pytest.raises(TypeError, match="expected dtype torch.float32.*got torch.float64"):
        layer(torch.zeros(4, 6, dtype=torch.float64))
    with pytest.raises(RepError, match="same group"):
        EquivariantLinear((2 * V)(SO(3)), (2 * V)(SO(2)))
    with pytest.raises(RepError, match="only equivariant linear map .* is zero"):
        EquivariantLinear((2 * V)(G), (3 * Scalar)(G), bias=False)
    with pytest.raises(ValueError, match="positive finite gain"):
        EquivariantLinear((2 * V)(G), (2 * V)(G), gain=0.0)
