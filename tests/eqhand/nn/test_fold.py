"""fold_batchnorm: conv -> BatchNorm (eval) folded into one convolution computes the same function."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from eqhand.nn.fold import fold_batchnorm, fold_conv_bn


def _pair(dtype=torch.float64, bias=True):
    torch.manual_seed(0)
    conv = nn.Conv2d(3, 6, 3, padding=1, bias=bias).to(dtype)
    bn = nn.BatchNorm2d(6).to(dtype)
    with torch.no_grad():
        bn.running_mean.uniform_(-1, 1)
        bn.running_var.uniform_(0.2, 2.0)
        bn.weight.uniform_(0.5, 1.5)
        bn.bias.uniform_(-0.5, 0.5)
    return conv.eval(), bn.eval()


@pytest.mark.parametrize("bias", [True, False])
def test_folded_pair_equals_conv_then_bn(bias):
    conv, bn = _pair(bias=bias)
    x = torch.randn(2, 3, 8, 8, dtype=torch.float64)
    with torch.no_grad():
        assert torch.allclose(fold_conv_bn(conv, bn)(x), bn(conv(x)), atol=1e-12, rtol=1e-12)


def test_fold_batchnorm_rewrites_nested_sequentials_and_keeps_the_rest():
    conv, bn = _pair()
    inner = nn.Sequential(nn.Conv2d(6, 6, 3, padding=1).double(), nn.BatchNorm2d(6).double())
    with torch.no_grad():
        inner[1].running_mean.uniform_(-1, 1)
        inner[1].running_var.uniform_(0.2, 2.0)
    net = nn.Sequential(conv, bn, nn.ReLU(), inner, nn.MaxPool2d(2)).eval()
    x = torch.randn(2, 3, 8, 8, dtype=torch.float64)
    folded = fold_batchnorm(net)
    assert not any(isinstance(m, nn.BatchNorm2d) for m in folded.modules())
    assert any(isinstance(m, nn.BatchNorm2d) for m in net.modules()), "the input module must be unchanged"
    with torch.no_grad():
        assert torch.allclose(folded(x), net(x), atol=1e-12, rtol=1e-12)


def test_float32_fold_is_rounding_close():
    conv, bn = _pair(torch.float32)
    x = torch.randn(2, 3, 8, 8)
    with torch.no_grad():
        a, b = fold_conv_bn(conv, bn)(x), bn(conv(x))
    assert ((a - b).abs().max() / b.abs().max()).item() < 1e-5


def test_negative_control_a_wrong_fold_is_detected():
    """The comparison above fails on a fold that forgets the running mean (the test can fail)."""
    conv, bn = _pair()
    wrong = fold_conv_bn(conv, bn)
    with torch.no_grad():
        scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
        wrong.bias += scale * bn.running_mean  # as if mu were 0
        x = torch.randn(2, 3, 8, 8, dtype=torch.float64)
        assert not torch.allclose(wrong(x), bn(conv(x)), atol=1e-6)


def test_training_mode_and_mismatched_channels_are_refused():
    conv, bn = _pair()
    with pytest.raises(ValueError, match="eval-mode"):
        fold_conv_bn(conv.train(), bn)
    with pytest.raises(ValueError, match="eval-mode"):
        fold_batchnorm(nn.Sequential(conv, bn).train())
    with pytest.raises(ValueError, match="channels"):
        fold_conv_bn(nn.Conv2d(3, 4, 3).double().eval(), bn.eval())
