"""The Lie derivative for continuous SO(2) image rotations (Gruver et al. 2023)."""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from controls import escnn_c8_stack
from eqcheck import C, ImageRotation, InvalidArgument, LieResult, lie_derivative, lie_derivative_layers, recording
from eqcheck.diagnose.lie import rotate_continuous

# eqcheck's own unit tests: their deliberately broken functions are no claim about the project.
pytestmark = pytest.mark.eqcheck_no_record


def _smooth(s: int = 33) -> torch.Tensor:
    """A smooth float64 image (3 channels): interpolation error is small on it."""
    yy, xx = torch.meshgrid(torch.linspace(-1, 1, s), torch.linspace(-1, 1, s), indexing="ij")
    img = torch.stack([torch.sin(3 * xx + yy), torch.cos(2 * yy - xx), torch.exp(-3 * (xx**2 + yy**2))])
    return img[None].to(torch.float64)


def _gaussian_conv() -> nn.Conv2d:
    """A 5x5 Gaussian blur (sigma 1 px) per channel: isotropic, so nearly SO(2)-equivariant."""
    conv = nn.Conv2d(3, 3, 5, bias=False).to(torch.float64)
    ax = torch.arange(5, dtype=torch.float64) - 2
    k = torch.exp(-(ax[:, None] ** 2 + ax[None, :] ** 2) / 2)
    with torch.no_grad():
        conv.weight.zero_()
        for i in range(3):
            conv.weight[i, i] = k / k.sum()
    return conv


def _random_conv() -> nn.Conv2d:
    torch.manual_seed(0)
    conv = nn.Conv2d(3, 3, 5, bias=False).to(torch.float64)
    with torch.no_grad():  # same gain as the blur, so the figures compare
        conv.weight.div_(conv.weight.sum((1, 2, 3), keepdim=True).abs())
    return conv


def test_continuous_rotation_follows_the_convention():
    x = torch.rand(2, 3, 9, 9, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    assert torch.allclose(rotate_continuous(x, math.pi / 2), torch.rot90(x, 1, dims=(-2, -1)), atol=1e-12)
    g = C(8).element(index=1)
    ref = ImageRotation(C(8)).interpolate(g, x)  # eqcheck's own 45-degree resampling
    assert torch.allclose(rotate_continuous(x, math.pi / 4, padding="zeros"), ref, atol=1e-12)


def test_isotropic_blur_has_a_far_smaller_lie_derivative_than_a_random_kernel():
    x = _smooth()
    blur = lie_derivative(_gaussian_conv(), x, out="image")
    rand = lie_derivative(_random_conv(), x, out="image")
    assert blur.kind == "mean |Lf|" and blur.region == "disc"
    assert rand.value > 20 * blur.value, (rand.value, blur.value)


def test_identity_and_linear_pointwise_maps_are_at_the_resampling_floor():
    x = _smooth()
    torch.manual_seed(1)
    mix = nn.Conv2d(3, 4, 1).to(torch.float64)
    for step in (1e-2, 1e-3):
        ident = lie_derivative(nn.Identity(), x, out="image", step=step).value
        lin = lie_derivative(mix, x, out="image", step=step).value
        assert ident < 0.1 * step  # |Lf| = O(h): rho(-h) rho(h) != 1 for bilinear resampling
        assert lin < 0.1 * step


def test_invariant_outputs():
    x = _smooth()
    disc_mean = lie_derivative(lambda t: (t * _disc(t.shape[-1])).mean((-1, -2)), x)
    one_row = lie_derivative(lambda t: t[..., 0, :].mean(-1), x)
    assert one_row.value > 50 * disc_mean.value
    assert one_row.region == "all"


def _disc(s):
    ax = torch.arange(s, dtype=torch.float64) - (s - 1) / 2
    return (ax[:, None] ** 2 + ax[None, :] ** 2 <= ((s - 1) / 2) ** 2).to(torch.float64)


def test_norm_choice_changes_the_kind():
    x = _smooth()
    f = _random_conv()
    a = lie_derivative(f, x, out="image", norm="mean_abs")
    b = lie_derivative(f, x, out="image", norm="sq")
    assert b.kind == "||Lf||^2 / n"
    assert b.value <= a.value * max(a.value, 1) * 100  # same field, another norm
    assert b.value >= a.value**2  # mean of squares >= square of mean (Jensen)


def test_per_layer_values_and_untested_layers():
    x = _smooth()
    torch.manual_seed(2)
    seq = nn.Sequential(_gaussian_conv(), nn.ReLU(), _random_conv(), nn.Flatten())
    with recording() as rec:
        out = lie_derivative_layers(seq, x, model_name="toy")
    by = {r.layer: r for r in out}
    assert [r.layer for r in out] == ["0", "1", "2", "3", "(model)"]
    assert by["2"].value > 20 * by["0"].value
    assert by["3"].status == "untested" and "image map" in by["3"].reason
    assert len(rec.sections["lie"]) == 5 and rec.sections["lie"][0]["model"] == "toy"


def test_escnn_model_and_layers():
    net = escnn_c8_stack(fields=2, size=17)
    x = _smooth(17)[:, :1]
    whole = lie_derivative(net, x)  # trivial input, trivial output fields: continuous actions exist
    assert whole.status == "measured" and whole.value > 0 and whole.region == "disc"
    layers = {r.layer: r for r in lie_derivative_layers(net, x.float())}
    assert layers["0"].status == "untested" and "regular" in layers["0"].reason
    assert layers["(model)"].status == "measured"


def test_bad_arguments():
    x = _smooth()
    with pytest.raises(InvalidArgument, match="step"):
        lie_derivative(nn.Identity(), x, step=0.0)
    with pytest.raises(InvalidArgument, match="norm"):
        lie_derivative(nn.Identity(), x, norm="l2")
    with pytest.raises(InvalidArgument, match="square"):
        lie_derivative(nn.Identity(), x[..., :-1])
    with pytest.raises(InvalidArgument, match="fibre"):
        lie_derivative(nn.Identity(), x, out="features")


def test_lie_result_round_trip():
    r = lie_derivative(nn.Identity(), _smooth(), out="image", record=False)
    assert LieResult.from_json(r.to_json()) == r


def test_the_relative_value_does_not_depend_on_the_output_scale():
    x = _smooth()
    rand = _random_conv()
    small = lie_derivative(rand, x, out="image", record=False)
    big = lie_derivative(lambda t: 1000.0 * rand(t), x, out="image", record=False)
    assert big.value == pytest.approx(1000 * small.value, rel=1e-9)  # absolute: output units per radian
    assert big.relative == pytest.approx(small.relative, rel=1e-9)  # relative: unit-free
    assert small.relative == pytest.approx(small.value / small.scale)
    sq = lie_derivative(rand, x, out="image", norm="sq", record=False)
    sq_big = lie_derivative(lambda t: 1000.0 * rand(t), x, out="image", norm="sq", record=False)
    assert sq_big.relative == pytest.approx(sq.relative, rel=1e-9)
    # Still telling models apart: the isotropic blur is far below the random kernel, relatively too.
    blur = lie_derivative(_gaussian_conv(), x, out="image", record=False)
    assert small.relative > 20 * blur.relative
    # Nothing to be relative to: an exactly zero output.
    zero = lie_derivative(lambda t: 0 * t, x, out="image", record=False)
    assert zero.value == 0 and zero.relative is None
    layers = lie_derivative_layers(nn.Sequential(_gaussian_conv(), _random_conv()), x, record=False)
    assert all(r.relative is not None and r.relative == pytest.approx(r.value / r.scale) for r in layers)


def test_an_empty_batch_is_refused():
    with pytest.raises(InvalidArgument, match="no entries"):
        lie_derivative(nn.Identity(), torch.rand(0, 3, 9, 9, dtype=torch.float64), out="image")
