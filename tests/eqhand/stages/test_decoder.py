"""Decoder (SO(3) EMLP, k V -> n V): equivariance through eqcheck under random rotations (not only
about z) in float64 and float32, no fixed template (D(0) = 0), negative controls, shapes and
errors, the paper-size parameter counts against Table 3."""

from __future__ import annotations

import pytest
import torch

from eqcheck import check_equivariance
from eqcheck.actions import RepAction
from eqcheck.groups import SO3
from eqhand.nn import count_parameters
from eqhand.stages.decoder import Decoder

TOL = {torch.float64: dict(atol=1e-12, rtol=1e-10), torch.float32: dict(atol=1e-6, rtol=1e-5)}


def actions(dec):
    return (
        RepAction(dec.in_rep, shape=(dec.in_points, 3)),
        RepAction(dec.out_rep, shape=(dec.out_points, 3)),
    )


def small(dtype=torch.float64, num_layers=3):
    torch.manual_seed(0)
    dec = Decoder(6, out_points=9, hidden_vectors=8, hidden_tensors=3, num_layers=num_layers)
    with torch.no_grad():
        for name, p in dec.named_parameters():
            if "biases" in name:
                p.normal_()
    return dec.to(dtype)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_equivariant_under_random_rotations(dtype):
    dec = small(dtype)
    x = torch.randn(4, 6, 3, dtype=dtype)
    res = check_equivariance(dec, x, *actions(dec), n_samples=6, seed=0, record=False, **TOL[dtype])
    assert res.passed, res.reason or res.worst
    about_z = [g for g in res.group_elements if g.radians is not None]
    assert len(about_z) < len(res.group_elements)  # general rotations were checked, not only Rz


def test_no_fixed_template():
    """An SO(3)-equivariant V -> V map has no bias: the zero input gives the zero mesh."""
    dec = small()
    assert dec(torch.zeros(2, 6, 3, dtype=torch.float64)).abs().max() == 0
    assert dec(torch.randn(2, 6, 3, dtype=torch.float64)).abs().max() > 1e-3


def test_negative_controls_are_detected():
    dec = small()
    x = torch.randn(4, 6, 3, dtype=torch.float64)
    in_a, out_a = actions(dec)
    # a fixed template added to the output: exactly what equivariance forbids
    template = torch.randn(9, 3, dtype=torch.float64)
    res = check_equivariance(lambda t: dec(t) + template, x, in_a, out_a, seed=0, record=False,
                             **TOL[torch.float64])
    assert res.status == "failed" and res.worst.rel_max > 1e-2
    # an output origin shifted off the rotation axis (the authors' normalisation)
    res = check_equivariance(lambda t: dec(t) + 0.05, x, in_a, out_a, seed=0, record=False, **TOL[torch.float64])
    assert res.status == "failed"


def test_shapes_and_errors():
    dec = Decoder(318, out_points=20, hidden_vectors=8, hidden_tensors=2, num_layers=2)
    assert dec(torch.randn(8, 318, 3)).shape == (8, 20, 3)
    with pytest.raises(ValueError, match=r"Decoder expected an input of shape \(B, 318, 3\), got \(8, 317, 3\)"):
        dec(torch.randn(8, 317, 3))
    with pytest.raises(TypeError, match="expected a torch.Tensor"):
        dec([[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="hidden_tensors to be an int >= 0"):
        Decoder(4, hidden_tensors=-1)
    assert Decoder(3, out_points=4, hidden_vectors=5, hidden_tensors=0, num_layers=1)(torch.randn(2, 3, 3)).shape == (
        2, 4, 3)


def test_paper_size_counts_match_table3():
    """The authors' decoder EMLP(318V -> 954V, SO(3), ch=318V + 10V^2, 2 layers): Table 3 gives
    0.52 M; the free dimension of its linear layers is 0.529 M (the table truncates, it seems)."""
    count = count_parameters(Decoder(318, 954, 318, 10, num_layers=2))
    assert 0.52e6 <= count.free_linear < 0.53e6
    assert round(count.dense_emlp / 1e6, 2) == 8.92  # what emlp.nn.pytorch stores (issue 3: 8.92 M)
