"""The layers' input checks under bfloat16 autocast: inside an autocast region the region's dtype is
accepted (the layers then compute in it, gradients reach the float32 parameters); outside it a
bf16 input to float32 parameters is still refused (the negative control), as are ints."""

from __future__ import annotations

import pytest
import torch
from emlp.reps import Scalar, V

from eqhand.nn import EMLP
from eqhand.stages.decoder import Decoder
from eqhand.stages.projection import Projection3D

from ._support import GROUPS


def small():
    G = GROUPS["SO(3)"]
    return EMLP((4 * V + Scalar)(G), (3 * V + 2 * Scalar)(G), hidden=(6 * V + 2 * V**2 + 2 * Scalar)(G),
                num_layers=2, generator=torch.Generator().manual_seed(0))


def test_emlp_runs_under_bf16_autocast_and_its_gradients_are_float32():
    net = small()
    x = torch.randn(5, net.layout_in.size)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = net(x.bfloat16())
    assert y.dtype == torch.bfloat16
    y.float().square().mean().backward()
    grads = [p.grad for p in net.parameters()]
    assert all(g is not None and g.dtype == torch.float32 and torch.isfinite(g).all() for g in grads)
    assert any(g.abs().max() > 0 for g in grads)
    with torch.no_grad():  # bf16 keeps about 3 significant digits: close to the float32 output, not equal
        ref = net(x)
    assert ((y.float() - ref).norm() / ref.norm()).item() < 0.1


def test_a_bf16_input_outside_autocast_is_refused():
    net = small()
    x = torch.randn(5, net.layout_in.size).bfloat16()
    with pytest.raises(TypeError, match="expected dtype torch.float32.*got torch.bfloat16"):
        net(x)
    with torch.autocast("cpu", dtype=torch.bfloat16), pytest.raises(TypeError, match="floating-point"):
        net(torch.ones(5, net.layout_in.size, dtype=torch.int64))


@pytest.mark.parametrize("stage", ["projection", "decoder"])
def test_the_emlp_stages_take_their_input_in_the_autocast_dtype(stage):
    torch.manual_seed(0)
    if stage == "projection":
        m, x = Projection3D(8, 6, hidden=8, num_layers=1), torch.randn(2, 8, 2)
    else:
        m, x = Decoder(6, 10, hidden_vectors=6, hidden_tensors=2, num_layers=1), torch.randn(2, 6, 3)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = m(x.bfloat16())
    y.float().sum().backward()
    assert all(p.grad is not None and p.grad.dtype == torch.float32 for p in m.parameters() if p.requires_grad)
    with pytest.raises(TypeError, match="got torch.bfloat16"):
        m(x.bfloat16())
