"""The C8 encoder: exact at the C4 elements (train and eval, float32 and float64), the 45-degree
error measured, the stride-2 negative control, export, the escnn traps, and bad input."""

from __future__ import annotations

import copy

import pytest
import torch
from escnn import gspaces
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


def _moment_45(enc, perm=None, *, size=64, kmax=0.05, seed=2) -> float:
    """The 45-degree error of ``enc`` (float64) on an exact input: a band-limited field rendered at
    the rotated pose, the output compared through its first angular moment (no interpolation on
    either side). ``perm``: permute each field's 8 fibre channels (a mutant)."""
    from eqcheck.inputs import AngularMoment, BandLimitedField, check_rendered

    field = BandLimitedField.at_pixel_bandwidth(kmax, size, batch=2, seed=seed)
    fa = FieldTypeAction(enc.out_type)
    idx = None if perm is None else torch.tensor([8 * f + j for f in range(enc.out_type.size // 8) for j in perm])

    def fn(x):
        y = enc(x).tensor
        return y if idx is None else y[:, idx]

    r = check_rendered(fn, lambda g: field.render(g, size), fa, [1, 3], group=G, summary=AngularMoment(fa),
                       rtol=BOUND_45, record=False)
    return max(e.rel_norm for e in r.elements)


#: The 45-degree bound of a 2-block encoder on exact inputs (64 px, kmax 0.05 cycles/px, angular
#: moment m=1, float64, untrained, field seed 2). Measured: max pooling 0.027, average 0.0044,
#: anti-aliased 0.0044; fibres pair-swapped 1.42-1.43 (53x above max pooling, 322x above average),
#: x5 automorphism 1.99 (74x). The old pooled-mean check on interpolated blobs (bound 0.2) measured
#: 0.075 for the correct encoder and 0.168 for the pair-swapped one, and passed both.
BOUND_45 = 0.1
PAIR_SWAP = [1, 0, 3, 2, 5, 4, 7, 6]


@pytest.mark.parametrize("pooling", ["max", "average", "antialiased"])
def test_45_degree_error_per_pooling_on_exact_inputs(pooling):
    """Side by side: each pooling's 45-degree error (exact inputs, no output interpolation),
    each exact at the quarter turns, each telling a pair-swapped fibre apart by 10x or more."""
    torch.manual_seed(0)
    enc = Encoder(fields=2, latent_fields=3, num_blocks=2, pooling=pooling).eval().to(torch.float64)
    x = torch.rand(2, 3, 32, 32, dtype=torch.float64, generator=torch.Generator().manual_seed(6))
    assert max(c4_errors(lambda t: enc(t).tensor, x, enc.out_type)) < 1e-12
    err, swapped = _moment_45(enc), _moment_45(enc, PAIR_SWAP)
    print(f"pooling {pooling}: 45-degree error {err:.3g} (exact inputs, moment m=1); pair-swapped {swapped:.3g} "
          f"({swapped / err:.0f}x)")
    assert 1e-5 < err < BOUND_45 and swapped > 10 * err, (err, swapped)


def test_pair_swap_and_x5_mutants_fail_at_45_degrees_only(encoder):
    """The mutants the quarter turns cannot see: exact at 90 degrees, caught at 45 by >= 10x."""
    torch.manual_seed(0)
    enc = Encoder(fields=2, latent_fields=3, num_blocks=2).eval().to(torch.float64)
    x = torch.rand(1, 3, 32, 32, dtype=torch.float64, generator=torch.Generator().manual_seed(7))
    ok = _moment_45(enc)
    for name, perm in (("pair-swap", PAIR_SWAP), ("x5", [(5 * j) % 8 for j in range(8)])):
        idx = torch.tensor([8 * f + j for f in range(enc.out_type.size // 8) for j in perm])
        assert max(c4_errors(lambda t: enc(t).tensor[:, idx], x, enc.out_type)) < 1e-12, name
        bad = _moment_45(enc, perm)
        print(f"{name}: 45-degree error {bad:.3g} vs correct {ok:.3g} ({bad / ok:.0f}x)")
        assert bad > BOUND_45 > ok and bad > 10 * ok, (name, bad, ok)


@pytest.mark.parametrize("pooling", ["average", "antialiased"])
def test_average_pool_exports_to_plain_torch(pooling):
    """escnn's average pools have no export(): the encoder's Downsample2x writes its own."""
    torch.manual_seed(0)
    enc = Encoder(fields=2, latent_fields=3, num_blocks=2, pooling=pooling).eval()
    x = torch.rand(2, 3, 32, 32)
    exported = enc.export()
    assert not any(isinstance(m, enn.EquivariantModule) for m in exported.modules())
    with torch.no_grad():
        assert torch.allclose(exported(x), enc(x).tensor, atol=1e-5, rtol=1e-5)
    assert max(c4_errors(exported, x, exported.out_type)) < 1e-5
    state = enc.state_dict()
    assert not any(k.endswith("blur.filter") for k in state)  # a constant of the module, rebuilt
    other = Encoder(fields=2, latent_fields=3, num_blocks=2, pooling=pooling)
    other.load_state_dict(state)
    with torch.no_grad():
        # exact by construction: the filters are rebuilt from the same weights by the same operations
        assert torch.equal(other.eval()(x).tensor, enc(x).tensor)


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
            # exact by construction: the filters are rebuilt from the same weights by the same operations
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
    with pytest.raises(ValueError, match="pooling"):
        Encoder(fields=1, pooling="median")
    with pytest.raises(ValueError, match="fields"):
        Encoder(fields=0)
