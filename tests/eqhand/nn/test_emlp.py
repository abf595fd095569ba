"""The EMLP stack: equivariance in float64 and float32, activations O(1) through the layers,
equivariance survives training steps, configuration errors, CUDA when present."""

from __future__ import annotations

import pytest
import torch
from emlp.reps import Scalar, V

from eqhand.nn import EMLP, EMLPBlock, RepError, count_parameters

from ._support import GROUPS, TOL, equivariance_error, rotations


def small(name, num_layers=2, **kw):
    G = GROUPS[name]
    return EMLP((4 * V + Scalar)(G), (3 * V + 2 * Scalar)(G), hidden=(6 * V + 2 * V**2 + 2 * Scalar)(G),
                num_layers=num_layers, **kw)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("name", ["SO(2)", "SO(3)"])
def test_equivariant(name, dtype):
    net = small(name, generator=torch.Generator().manual_seed(0)).to(dtype)
    x = torch.randn(6, net.layout_in.size, dtype=dtype)
    assert equivariance_error(net, x, net.layout_in, net.layout_out, rotations(name, 4)) < TOL[dtype]


def test_still_equivariant_after_training_steps():
    torch.manual_seed(0)
    net = small("SO(3)").double()
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    x = torch.randn(16, net.layout_in.size, dtype=torch.float64)
    target = torch.randn(16, net.layout_out.size, dtype=torch.float64)
    losses = []
    for _ in range(5):
        opt.zero_grad()
        loss = (net(x) - target).square().mean()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0]  # last/first measured 0.13-0.66 over init seeds 0-9: a wide margin
    assert equivariance_error(net, x, net.layout_in, net.layout_out, rotations("SO(3)", 4)) < 1e-10


def test_activations_stay_order_one_through_the_layers():
    G = GROUPS["SO(3)"]
    net = EMLP((64 * V)(G), (64 * V)(G), hidden=(96 * V + 4 * V**2)(G), num_layers=4)
    groups = net.layout_in.to_groups(torch.randn(256, net.layout_in.size))
    moments = []
    with torch.no_grad():
        for layer in net.network:
            groups = layer.forward_groups(groups)
            moments.append(torch.cat([g.flatten(1) for g in groups.values()], 1).square().mean().item())
    assert len(moments) == 5
    assert all(0.1 < m < 10.0 for m in moments), moments


def test_flat_forward_of_a_block_matches_the_stack():
    net = small("SO(3)").double()
    x = torch.randn(3, net.layout_in.size, dtype=torch.float64)
    h = x
    for layer in net.network:
        h = layer(h)
    assert torch.allclose(h, net(x), atol=1e-12)


def test_blocks_declare_their_reps():
    net = small("SO(2)")
    assert net.in_rep.size() == net.layout_in.size and net.out_rep.size() == net.layout_out.size
    for block in net.network:
        assert block.in_rep is not None and block.out_rep is not None
    assert isinstance(net.network[0], EMLPBlock) and len(net.network) == 3
    assert count_parameters(net).stored == sum(p.numel() for p in net.parameters())


def test_hidden_list_and_zero_layers():
    G = GROUPS["SO(3)"]
    net = EMLP((2 * V)(G), (2 * V)(G), hidden=[(3 * V)(G), (4 * V + V**2)(G)], num_layers=2)
    assert [h.counts for h in net.hidden_layouts] == [{1: 3}, {1: 4, 2: 1}]
    linear_only = EMLP((2 * V)(G), (2 * V)(G), hidden=(3 * V)(G), num_layers=0)
    assert len(linear_only.network) == 1
    with pytest.raises(ValueError, match="expected 3 hidden reps"):
        EMLP((2 * V)(G), (2 * V)(G), hidden=[(3 * V)(G)], num_layers=3)
    with pytest.raises(ValueError, match="non-negative int"):
        EMLP((2 * V)(G), (2 * V)(G), hidden=(3 * V)(G), num_layers=-1)
    with pytest.raises(RepError, match="hidden reps over SO\\(3\\)"):
        EMLP((2 * V)(G), (2 * V)(G), hidden=(3 * V)(GROUPS["SO(2)"]), num_layers=1)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu():
    net = small("SO(3)", generator=torch.Generator().manual_seed(0))
    x = torch.randn(4, net.layout_in.size)
    y_cpu = net(x)
    net_gpu = net.to("cuda")
    y_gpu = net_gpu(x.cuda())
    assert torch.allclose(y_gpu.cpu(), y_cpu, atol=1e-5, rtol=1e-4)
    y_gpu.square().sum().backward()
    assert all(p.grad is not None and p.grad.is_cuda for p in net_gpu.parameters())
