"""The C8 encoder: exact at the C4 elements (train and eval, float32 and float64), the 45-degree
error measured, the stride-2 negative control, export, the escnn traps, and bad input."""

from __future__ import annotations

import copy

import pytest
import torch
from escnn import gspaces
from model_standins import blob_images
from escnn import nn as enn

from eqcheck import check_equivariance, compare_precision
from eqcheck.actions import FieldTypeAction, ImageRotation
from eqcheck.groups import C
from eqhand.stages.encoder import Encoder, ExportedEncoder

G = C(8)
QUARTER = [G.element(index=k) for k in (0, 2, 4, 6)]
TOL = {torch.float32: 1e-5, torch.float64: 1e-12}


def rel(a: torch.Tensor, b: torch.Tensor) -> float:
    return ((a - b).norm() / b.norm()).item()


def c4_errors(fn, x: torch.Tensor, out_type) -> list[float]:
    """Relative error of fn(g x) vs g fn(x) for the four 90-degree rotations."""
    image, field = ImageRotation(G), FieldTypeAction(out_type)
    with torch.no_grad():
        y = fn(x)
        return [rel(fn(image(g, x)), field(g, y)) for g in QUARTER]


@pytest.fixture(scope="module")
def encoder() -> Encoder:
    torch.manual_seed(0)
    return Encoder(fields=2, latent_fields=3).eval()


def test_shapes_and_declared_types(encoder):
    assert encoder.in_type.size == 3 and encoder.out_type.size == 3 * 8
    assert all(r.name == "regular" for r in encoder.out_type.representations)
    for side in (32, 64):
        y = encoder(torch.rand(2, 3, side, side))
        assert isinstance(y, enn.GeometricTensor) and y.type == encoder.out_type
        assert y.tensor.shape == (2, 24, side // 32, side // 32)
    assert encoder.evaluate_output_shape((2, 3, 64, 64)) == (2, 24, 2, 2)


def test_paper_size_is_near_the_papers_encoder_count():
    n = sum(p.numel() for p in Encoder(fields=8).parameters())
    assert abs(n / 1e6 - 0.06) < 0.005, f"{n} parameters, the paper's encoder has 0.06 M"


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("mode", ["eval", "train"])
def test_exact_at_c4_elements(encoder, dtype, mode):
    enc = copy.deepcopy(encoder).to(dtype)
    enc.train(mode == "train")
    x = torch.rand(4, 3, 64, 64, dtype=dtype, generator=torch.Generator().manual_seed(1))
    errors = c4_errors(lambda t: enc(t).tensor, x, enc.out_type)
    assert max(errors) < TOL[dtype], f"{mode} {dtype}: errors {errors}"


def test_eqcheck_reads_the_declared_types_and_finds_rounding_only(encoder):
    # eqcheck infers the actions from in_type / out_type; the float32 -> float64 drop says rounding.
    x = torch.rand(2, 3, 64, 64, generator=torch.Generator().manual_seed(5))
    result = check_equivariance(encoder, x, elements=[0, 2, 4, 6], record=False)
    assert result.passed and len(result.exact_elements) == 4
    assert compare_precision(encoder, x, elements=[G.element(index=2)]).verdict == "rounding"
    broken = Encoder(fields=2, downsample="stride").eval()
    assert not check_equivariance(broken, x, elements=[0, 2, 4, 6], record=False).passed


def test_45_degree_error_is_measured_and_not_exact(encoder):
    # Odd multiples of 45 degrees interpolate the image and the latent: approximate, not exact.
    # On the pooled latent (what the vector map reads) the field's own spatial part drops out.
    x = blob_images(4, 64, seed=2)
    image = ImageRotation(G, interpolation="bilinear", mask="circle")
    field = FieldTypeAction(encoder.out_type)
    g = G.element(index=1)
    with torch.no_grad():
        pooled = encoder(image(g, x)).tensor.mean((-2, -1))
        expected = field(g, encoder(image.mask(x)).tensor.mean((-2, -1)))
    err = rel(pooled, expected)
    print(f"encoder 45-degree relative error on the pooled latent (64 px, bilinear, disc mask): {err:.3g}")
    assert 1e-3 < err < 0.2, err  # measured about 0.05 (untrained, smooth images)


def test_stride_two_downsampling_breaks_exactness():
    # Negative control: a stride-2 convolution on even sizes moves the rotation centre off the grid.
    torch.manual_seed(0)
    broken = Encoder(fields=2, downsample="stride").eval()
    x = torch.rand(2, 3, 64, 64, generator=torch.Generator().manual_seed(3))
    errors = c4_errors(lambda t: broken(t).tensor, x, broken.out_type)
    assert errors[0] < 1e-6 and min(errors[1:]) > 1e-2, errors


def test_export_matches_live_and_is_plain_torch(encoder):
    x = torch.rand(2, 3, 64, 64)
    exported = encoder.export()
    assert isinstance(exported, ExportedEncoder) and exported.out_type == encoder.out_type
    assert not any(isinstance(m, enn.EquivariantModule) for m in exported.modules())
    with torch.no_grad():
        assert torch.allclose(exported(x), encoder(x).tensor, atol=1e-5, rtol=1e-5)
        errors = c4_errors(exported, x, exported.out_type)
    assert max(errors) < 1e-5, errors


def test_in_place_float64_cast_leaves_escnn_cache_alone():
    # kernel 7: a configuration no other test builds, so a failure cannot leak into other tests.
    enc = Encoder(fields=1, num_blocks=1, kernel_size=7)
    enc.to(torch.float64)
    assert enc(torch.rand(1, 3, 8, 8, dtype=torch.float64)).tensor.dtype == torch.float64
    gs = gspaces.rot2dOnR2(8)
    t = enn.FieldType(gs, [gs.regular_repr])
    fresh = enn.R2Conv(t, t, 7, padding=3)
    assert fresh(enn.GeometricTensor(torch.rand(1, 8, 8, 8), t)).tensor.dtype == torch.float32


def test_eval_mode_deepcopy_and_state_dict_across_modes(encoder):
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        y = encoder(x).tensor
    copy.deepcopy(encoder)  # escnn's own eval-mode filters would refuse
    state = encoder.state_dict()
    assert not any(k.endswith(("filter", "expanded_bias", "sampled_basis")) for k in state)
    for mode in (True, False):
        other = Encoder(fields=2, latent_fields=3).train(mode)
        other.load_state_dict(state)
        with torch.no_grad():
            assert torch.equal(other.eval()(x).tensor, y)


@pytest.mark.parametrize(
    "shape, match",
    [
        ((2, 1, 64, 64), "expected \\(B, 3, H, W\\)"),
        ((2, 3, 64, 32), "H = W"),
        ((2, 3, 48, 48), "divisible by 32"),
        ((3, 64, 64), "got \\(3, 64, 64\\)"),
    ],
)
def test_bad_input_says_what_was_expected(encoder, shape, match):
    with pytest.raises(ValueError, match=match):
        encoder(torch.rand(*shape))


def test_bad_arguments():
    with pytest.raises(TypeError, match="floating-point"):
        Encoder(fields=1, num_blocks=1)(torch.zeros(1, 3, 8, 8, dtype=torch.uint8))
    with pytest.raises(ValueError, match="odd"):
        Encoder(fields=1, kernel_size=4)
    with pytest.raises(ValueError, match="downsample"):
        Encoder(fields=1, downsample="avg")
    with pytest.raises(ValueError, match="fields"):
        Encoder(fields=0)
