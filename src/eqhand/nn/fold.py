r"""Inference-time folding of a BatchNorm into the convolution before it (plain torch, eval mode).

For a convolution ``y = W * x + b`` followed by an eval-mode BatchNorm with running statistics
``mu, sigma^2``, scale ``gamma`` and shift ``beta``, per output channel ``c``

.. math::

    \mathrm{BN}(W * x + b)_c = \frac{\gamma_c}{\sqrt{\sigma_c^2 + \epsilon}} (W * x + b - \mu)_c + \beta_c
    = (W' * x + b')_c ,
    \qquad W'_c = s_c W_c,\; b'_c = s_c (b_c - \mu_c) + \beta_c,\; s_c = \frac{\gamma_c}{\sqrt{\sigma_c^2 + \epsilon}} ,

so one convolution computes both (equal up to float rounding: the product ``s W`` is rounded once).
The folded weights are computed in float64 and rounded once to the module's dtype.

:func:`fold_batchnorm` rewrites every ``Conv2d -> BatchNorm2d`` pair inside ``nn.Sequential``
containers of an eval-mode module (a copy; the input is unchanged). Used by
:meth:`eqhand.stages.encoder.Encoder.export`, whose exported plain-torch network is a chain of
``Sequential`` s.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

__all__ = ["fold_batchnorm", "fold_conv_bn"]


@torch.no_grad()
def fold_conv_bn(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> nn.Conv2d:
    """A new ``Conv2d`` computing ``bn(conv(x))`` of the eval-mode pair (see the module docstring)."""
    if conv.training or bn.training:
        raise ValueError("fold_conv_bn: expected eval-mode modules (call .eval() first): a training-mode "
                         "BatchNorm normalises with the batch's statistics, which cannot be folded")
    if bn.running_mean is None or bn.running_var is None:
        raise ValueError("fold_conv_bn: the BatchNorm has no running statistics (track_running_stats=False)")
    if bn.num_features != conv.out_channels:
        raise ValueError(f"fold_conv_bn: the BatchNorm has {bn.num_features} channels but the convolution "
                         f"outputs {conv.out_channels}")
    dtype = conv.weight.dtype
    w = conv.weight.double()
    b = conv.bias.double() if conv.bias is not None else torch.zeros(conv.out_channels, dtype=torch.float64,
                                                                      device=w.device)
    gamma = bn.weight.double() if bn.weight is not None else torch.ones_like(b)
    beta = bn.bias.double() if bn.bias is not None else torch.zeros_like(b)
    scale = gamma / torch.sqrt(bn.running_var.double() + bn.eps)
    fused = copy.deepcopy(conv)
    fused.weight = nn.Parameter((w * scale.view(-1, *([1] * (w.dim() - 1)))).to(dtype), requires_grad=False)
    fused.bias = nn.Parameter((scale * (b - bn.running_mean.double()) + beta).to(dtype), requires_grad=False)
    return fused.eval()


def _fold_in_place(module: nn.Module) -> None:
    for child in module.children():
        _fold_in_place(child)
    if not isinstance(module, nn.Sequential):
        return
    items = list(module)
    out: list[nn.Module] = []
    i = 0
    while i < len(items):
        here, after = items[i], items[i + 1] if i + 1 < len(items) else None
        if isinstance(here, nn.Conv2d) and isinstance(after, nn.BatchNorm2d) and after.track_running_stats:
            out.append(fold_conv_bn(here, after))
            i += 2
        else:
            out.append(here)
            i += 1
    module._modules.clear()
    for j, m in enumerate(out):
        module.add_module(str(j), m)


def fold_batchnorm(module: nn.Module) -> nn.Module:
    """An eval-mode copy of ``module`` with every ``Conv2d -> BatchNorm2d`` pair in a Sequential folded."""
    if module.training:
        raise ValueError("fold_batchnorm: expected an eval-mode module (call .eval() first)")
    out = copy.deepcopy(module).eval()
    _fold_in_place(out)
    return out
