"""Encoder: image rotation on Z^2 -> C8 regular-field action on the latent grid.

``E(rot_ccw(x, g)) == rho_reg(g) . E(x)`` (fibre permutation and spatial rotation of the latent):
exact for the C4 elements (pixel permutations), approximate for the odd multiples of 45 degrees.
The last section checks isotropy at 45 degrees where a C4-symmetric, non-isotropic filter would
break it (the stage alone, zero-mean band-limited inputs, a band-pass moment, a refinement ladder).
"""

from __future__ import annotations

import copy
import math

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

import eqcheck
from eqcheck import C, FieldTypeAction, ImageRotation
from eqcheck.results.recorder import record_entry
from eqcheck.strategies import exact_elements

pytestmark = pytest.mark.equivariance

C8 = C(8)
IMAGE = ImageRotation(C8)

#: The encoder's 45-degree check: inputs rendered exactly at the rotated pose (a band-limited
#: field, kmax 0.05 cycles/px, sampled on the rotated grid: no input interpolation) and the
#: output compared through its first angular moment sum_p w(r) ((x - i y)/R) F(p), which
#: transforms by e^{-i theta} rho(g) (no output interpolation). Measured on the untrained 2-block
#: encoder (64 px, 16x16 latent, float64): correct 0.024 (max pooling); fibre pair-swap 1.35,
#: reversed fibre 1.35, x5 automorphism 1.75 (57-74x). The plain spatial mean (moment 0)
#: separated them only 35-49x at this bandwidth and 1-7x at kmax 0.1-0.2. The bound sits 4x
#: above the correct figure and >10x below every mutant.
ENCODER_45_BOUND = 0.1
KMAX, SIZE = 0.05, 64
FIBRE_MUTANTS = {
    "pair-swap": [1, 0, 3, 2, 5, 4, 7, 6],  # C4-exact: wrong at 45 degrees only
    "reversed": [0, 7, 6, 5, 4, 3, 2, 1],   # a reflection: exact at 0 and 180 only
    "x5": [(5 * j) % 8 for j in range(8)],  # the automorphism g -> g^5 (frequency 5): C4-exact
}


def permuted(fn, size, perm):
    """``fn`` with each regular field's 8 fibre channels permuted by ``perm`` (a mutant)."""
    idx = torch.tensor([8 * f + j for f in range(size // 8) for j in perm])
    return lambda x: fn(x).tensor[:, idx]


def field_render(kmax=KMAX, size=SIZE, dtype=torch.float64, seed=1, batch=2):
    from eqcheck.inputs import BandLimitedField

    field = BandLimitedField.at_pixel_bandwidth(kmax, size, batch=batch, seed=seed)
    return lambda g: field.render(g, size, dtype=dtype)


def moment_check(fn, out_type, render, elements=range(8), record=False, **kw):
    from eqcheck.inputs import AngularMoment, check_rendered

    fa = FieldTypeAction(out_type)
    return check_rendered(fn, render, fa, list(elements), group=C8, summary=AngularMoment(fa),
                          rtol=ENCODER_45_BOUND, record=record, **kw)


def odd_error(result):
    return max(e.rel_norm for e in result.elements if not e.exact)


@pytest.fixture(scope="module")
def encoder(emlp_model):
    return emlp_model.encoder


@pytest.fixture(scope="module")
def shallow_encoder():
    from eqhand.stages.encoder import Encoder

    torch.manual_seed(0)
    return Encoder(2, 4, num_blocks=2).eval()


@given(g=exact_elements(IMAGE), seed=st.integers(0, 2**16), size=st.sampled_from([32, 64]))
def test_encoder_exact_at_quarter_turns(encoder, g, seed, size):
    x = torch.rand(2, 3, size, size, generator=torch.Generator().manual_seed(seed))
    eqcheck.assert_equivariant(
        encoder, x, IMAGE, FieldTypeAction(encoder.out_type), elements=[g],
        model="EMLP", stage="encoder", name="encoder: image -> C8 regular fields (C4 elements)",
    )


def test_encoder_rounding_not_breakage(encoder):
    """float32 and float64 at the exact elements: the error shrinks by orders of magnitude."""
    x = torch.rand(1, 3, 32, 32, generator=torch.Generator().manual_seed(1))
    p = eqcheck.compare_precision(encoder, x, IMAGE, FieldTypeAction(encoder.out_type), elements=[2, 4, 6])
    assert p.verdict == "rounding", p


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32], ids=["float64", "float32"])
def test_encoder_every_c8_element_on_exact_inputs(shallow_encoder, dtype):
    """All eight C8 elements, float64 and float32: rounding at the quarter turns, the encoder's own
    discretisation error (no harness interpolation on either side) at the odd multiples of 45."""
    enc = copy.deepcopy(shallow_encoder).to(dtype)
    r = moment_check(enc, enc.out_type, field_render(dtype=dtype), record=True, dtype=dtype, model="EMLP",
                     stage="encoder", name=f"encoder: exact inputs, angular moment m=1 (all C8, {dtype})")
    assert r.status == "passed", eqcheck.format_result(r)
    worst = odd_error(r)
    print(f"encoder 45-degree error (exact inputs, moment m=1, {dtype}): {worst:.3g}, bound {ENCODER_45_BOUND}")
    assert worst > 1e-4, "45 degrees is off the grid: a rounding-level error means nothing was rotated"


@pytest.mark.parametrize("mutant", sorted(FIBRE_MUTANTS))
def test_negative_control_fibre_mutant_caught_at_45_degrees_with_margin(shallow_encoder, mutant):
    """Fibre permutations that the quarter-turn checks cannot all see are caught at 45 degrees,
    at least 10x above the correct encoder's error on the same inputs."""
    enc = copy.deepcopy(shallow_encoder).double()
    render = field_render()
    ok = moment_check(enc, enc.out_type, render, elements=[1, 3])
    bad = moment_check(permuted(enc, enc.out_type.size, FIBRE_MUTANTS[mutant]), enc.out_type, render, elements=[1, 3])
    margin = odd_error(bad) / odd_error(ok)
    print(f"encoder {mutant}: 45-degree error {odd_error(bad):.3g} vs correct {odd_error(ok):.3g}: margin {margin:.0f}x")
    assert ok.status == "passed" and bad.status == "failed", eqcheck.format_result(bad)
    assert margin >= 10, margin


def test_encoder_45_degree_error_falls_with_refinement(shallow_encoder):
    """The refinement verdict: one continuous band-limited field rendered at 32, 64 and 128 px
    (0.2, 0.1, 0.05 cycles/px). The correct encoder's 45-degree error falls (a discretisation
    error, measured slope 1.2-1.3); a mutant's plateaus at a floor (slope ~0, floor 1.4-2)."""
    from eqcheck.inputs import BandLimitedField
    from eqcheck.inputs.refinement import refine

    live = copy.deepcopy(shallow_encoder).double()
    seen: dict = {}

    def enc(x):  # the mutants permute the output: one encoder pass per input serves all four
        key = (tuple(x.shape), x.numpy().tobytes())
        if key not in seen:
            seen[key] = live(x)
        return seen[key]

    field = BandLimitedField(bandwidth=3.2, batch=1, seed=1)  # cycles per half side
    ladder = [32, 64, 128]
    verdicts = {}
    for name, fn in [("correct", enc)] + [(m, permuted(enc, live.out_type.size, p)) for m, p in FIBRE_MUTANTS.items()]:
        def error(S, fn=fn):
            # float64 whatever --eqcheck-dtype says: fn closes over the float64 encoder, so no cast reaches it
            return odd_error(moment_check(fn, live.out_type, lambda g: field.render(g, S), elements=[1, 3],
                                          dtype="float64"))

        v = verdicts[name] = refine(error, ladder, level_of=field.cycles_per_pixel)
        print(f"refinement {name}: {v.status}, slope {v.slope:.2f}, floor {v.floor}, errors {[f'{e:.3g}' for e in v.errors]}")
    assert verdicts["correct"].passed, verdicts["correct"].reason
    for m in FIBRE_MUTANTS:
        assert verdicts[m].status == "failed" and verdicts[m].floor > 10 * verdicts["correct"].errors[-1], verdicts[m].reason


def test_output_interpolation_share_by_round_trip(shallow_encoder):
    """Why the output side is compared by a moment, not by rotating the latent: on the same exact
    inputs, interpolating the 16x16 output field at 45 degrees (bilinear, disc mask) measured 0.12
    for the correct encoder, and the output action's own round trip g^-1.(g.y) measured 0.14: the
    harness's interpolation, not the encoder, is nearly all of it (the moment gives 0.024)."""
    from eqcheck.inputs import output_round_trip
    from eqcheck.inputs.summaries import relative_error

    enc = copy.deepcopy(shallow_encoder).double()
    render, g = field_render(), C8.element(index=1)
    fa = FieldTypeAction(enc.out_type, mask="circle")
    with torch.no_grad():
        y0, y1 = enc(render(None)).tensor, enc(render(g)).tensor
    interpolated = relative_error(fa.mask(y1), fa(g, y0))
    share = output_round_trip(fa, g, y0)
    moment = odd_error(moment_check(enc, enc.out_type, render, elements=[1]))
    print(f"encoder at 45 degrees, exact inputs: interpolated output {interpolated:.3g}, its round trip {share:.3g}, "
          f"angular moment {moment:.3g}")
    assert share > 0.5 * interpolated and interpolated > 3 * moment, (interpolated, share, moment)


def test_encoder_error_versus_angle(shallow_encoder):
    """The curve for the report, over every angle, with no interpolation anywhere: a band-limited
    field rendered at each angle, and the first angular moment of the group-pooled (C8-invariant)
    latent ``max_g f(x)[g]``, which turns by ``e^{-i theta}``. Rounding at multiples of 90 degrees,
    the encoder's own discretisation error between."""
    from eqcheck import SO2
    from eqcheck.inputs.summaries import angular_moment, relative_error

    so2 = SO2()
    enc = copy.deepcopy(shallow_encoder).double()
    render = field_render(seed=4, batch=1)
    n = enc.out_type.size

    def moment(img):
        z = enc(img).tensor
        return angular_moment(z.view(z.shape[0], n // 8, 8, *z.shape[-2:]).amax(dim=2), 1)

    angles = list(range(0, 361, 15))
    errors = []
    with torch.no_grad():
        base = moment(render(None))
        for a in angles:
            g = so2.element(degrees=a)
            errors.append(relative_error(moment(render(g)), complex(math.cos(g.radians), -math.sin(g.radians)) * base))
    exact = [e for a, e in zip(angles, errors) if a % 90 == 0]
    between = [e for a, e in zip(angles, errors) if a % 45 != 0]
    assert max(exact) < 1e-10, exact
    assert 1e-4 < min(between) and max(between) < 0.5, (min(between), max(between))  # measured 0.044-0.11
    record_entry("curves", {
        "name": "encoder (group-pooled latent, angular moment m=1) error vs angle", "model": "EMLP",
        "stage": "encoder", "dtype": "float64", "angles_deg": angles, "rel_error": errors,
        "inputs": "band-limited field rendered at each angle (exact, kmax 0.05 cycles/px); no output interpolation",
    })


def test_negative_control_stride_two_encoder_fails():
    """The same encoder with stride-2 convolutions instead of 2x2 max-pooling, on an even-sized
    grid: the rotation centre leaves the sampling grid and even the quarter turns break."""
    from eqhand.stages.encoder import Encoder

    torch.manual_seed(0)
    broken = Encoder(2, 4, num_blocks=5, downsample="stride").eval()
    x = torch.rand(1, 3, 64, 64, generator=torch.Generator().manual_seed(5))
    r = eqcheck.check_equivariance(broken, x, IMAGE, FieldTypeAction(broken.out_type), elements=[2], record=False)
    assert r.status == "failed" and r.elements[0].rel_max > 1e-2, eqcheck.format_result(r)


# --- isotropy at 45 degrees: C4-symmetric, non-isotropic linear filters are caught -------------
#
# A filter whose stencil the quarter turns map onto itself (plus-shaped, square, diamond:
# eqcheck.mutants.filters) is exact at 90 degrees and isotropic to second order in |k| r; its
# 45-degree break is of fourth order, so the checks above miss it (why, with the figures:
# docs/MUTANTS.md, "Anisotropic filters"). These checks look where the break lives:
# * the stage that would hold it, alone: the encoder's front end without pooling (whose own
#   45-degree error, 2-3 %, would hide a fourth-order defect), one residual block without its skip;
# * zero-mean band-limited inputs whose energy lies at 0.08-0.15 cycles/px, where |k| r of a
#   4-pixel stencil is 0.3-0.6;
# * the band-pass angular moment at 0.1 cycles/px (eqcheck.inputs.summaries), which sees the
#   output's structure at that scale instead of averaging it out;
# * a refinement ladder (64, 128, 256 px of one continuous field) on which a correct stage's error
#   falls and a filter whose radius is a fixed share of the grid plateaus.
# The bounds sit a stated factor above the correct stages' measured errors; the kill margins of
# every anisotropic-filter mutant are in docs/MUTANTS.md.
BAND = 0.1  # cycles per pixel of the band-pass moment
FRONT_END_45_BOUND = 0.03  # measured correct 0.0215 (float64 and float32): 1.4x headroom
BLOCK_45_BOUND = 0.025  # measured correct 0.0188 (block(x) - x): 1.33x headroom


@pytest.fixture(scope="module")
def front_end():
    """The encoder class with no residual block: stem R2Conv -> BN -> ReLU -> final R2Conv, 64 px in,
    64 px out (no pooling, whose own 45-degree error would hide a fourth-order defect)."""
    from eqhand.stages.encoder import Encoder

    torch.manual_seed(0)
    return Encoder(2, 4, num_blocks=0).eval()


@pytest.fixture(scope="module")
def one_block_encoder():
    from eqhand.stages.encoder import Encoder

    torch.manual_seed(0)
    return Encoder(2, 4, num_blocks=1).eval()


def residual_block(encoder, dtype):
    """The encoder's first residual block, from a ``dtype`` copy of the whole encoder (which keeps
    the exactly C4-symmetric float64 bases: a block cast alone keeps float32 ones)."""
    return copy.deepcopy(encoder).to(dtype).net[3]


def band_check(fn, out_type, render, dtype, bound, **kw):
    from eqcheck.inputs import AngularMoment, check_rendered

    fa = FieldTypeAction(out_type)
    return check_rendered(fn, render, fa, list(range(8)), group=C8, summary=AngularMoment(fa, 1, frequency=BAND),
                          rtol=bound, dtype=dtype, **kw)


def block_scene(block, dtype, size=64, seed=1, kmin=0.08, kmax=0.15, bandwidth=None):
    """``render(g)``: a zero-mean band-limited regular field at the rotated pose, ``rho(g) x(R(-theta) p)``
    (the fibre permuted exactly, the plane sampled exactly)."""
    from eqcheck.inputs import BandLimitedField

    fa = FieldTypeAction(block.in_type)
    if bandwidth is None:
        field = BandLimitedField.at_pixel_bandwidth(kmax, size, kmin=kmin, channels=block.in_type.size, batch=2,
                                                    seed=seed, offset=0.0)
    else:
        field = BandLimitedField(bandwidth=bandwidth, channels=block.in_type.size, batch=1, seed=seed, offset=0.0)

    def render(g):
        x = field.render(g, size, dtype=dtype)
        return x if g is None else torch.einsum("ij,bjhw->bihw", fa.fibre_matrix(g).to(dtype), x)

    return render


def block_minus_input(block):
    """``x -> block(x) - x``: equivariant when the block is (a difference of equivariant maps), and
    the identity skip no longer dilutes what the block's body does."""
    from escnn import nn as enn

    return lambda x: block(enn.GeometricTensor(x, block.in_type)).tensor - x


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32], ids=["float64", "float32"])
def test_front_end_every_c8_element_band_pass(front_end, dtype):
    """The encoder's front end at all eight C8 elements on a zero-mean band-limited image (up to
    0.15 cycles/px), compared through the band-pass moment: rounding at the quarter turns, its own
    discretisation error at 45 degrees, bounded. Kills the anisotropic-filter mutants at the
    encoder's input and output (docs/MUTANTS.md has the margins)."""
    from eqcheck.inputs import BandLimitedField

    enc = copy.deepcopy(front_end).to(dtype)
    field = BandLimitedField.at_pixel_bandwidth(0.15, 64, batch=2, seed=1, offset=0.0)
    r = band_check(enc, enc.out_type, lambda g: field.render(g, 64, dtype=dtype), dtype, FRONT_END_45_BOUND,
                   model="EMLP", stage="encoder", name=f"encoder front end: band-pass moment, all C8 ({dtype})")
    print(f"front end 45-degree error (band-pass {BAND} cycles/px, {dtype}): {odd_error(r):.4g}, bound {FRONT_END_45_BOUND}")
    assert r.status == "passed", eqcheck.format_result(r)
    assert odd_error(r) > 1e-3, "45 degrees is off the grid: a rounding-level error means nothing was rotated"


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32], ids=["float64", "float32"])
def test_residual_block_every_c8_element_band_pass(one_block_encoder, dtype):
    """One residual block alone (``x -> block(x) - x``) on a zero-mean band-limited regular field
    (0.08-0.15 cycles/px) rendered at each C8 pose: kills the filters inside a block."""
    block = residual_block(one_block_encoder, dtype)
    r = band_check(block_minus_input(block), block.out_type, block_scene(block, dtype), dtype, BLOCK_45_BOUND,
                   model="EMLP", stage="encoder", name=f"encoder residual block: band-pass moment, all C8 ({dtype})")
    print(f"residual block 45-degree error (band-pass {BAND} cycles/px, {dtype}): {odd_error(r):.4g}, bound {BLOCK_45_BOUND}")
    assert r.status == "passed", eqcheck.format_result(r)
    assert odd_error(r) > 1e-3


def test_front_end_and_block_45_degree_errors_fall_with_refinement(front_end, one_block_encoder):
    """One continuous zero-mean field (4.8 cycles per half side) at 64, 128 and 256 px, the band-pass
    frequency scaled with the grid (6.4 / S cycles/px: the same continuous frequency): the correct
    stages' 45-degree errors fall (a discretisation error); a filter whose radius is a fixed share
    of the grid keeps its anisotropy in the continuous image, and its error plateaus."""
    from eqcheck.inputs import AngularMoment, BandLimitedField, check_rendered
    from eqcheck.inputs.refinement import refine

    enc, block = copy.deepcopy(front_end).double(), residual_block(one_block_encoder, torch.float64)
    image = BandLimitedField(bandwidth=4.8, batch=1, seed=2, offset=0.0)
    ladder = [64, 128, 256]

    def error(fn, out_type, render_at):
        fa = FieldTypeAction(out_type)
        # float64 by construction (the stages are cast to it, and a ladder's finest error, 4e-4, sits
        # near float32's floor), so it stays float64 under `--eqcheck-dtype float32` (the mutant runs)
        return lambda S: odd_error(check_rendered(fn, render_at(S), fa, [1, 3], group=C8, record=False,
                                                  summary=AngularMoment(fa, 1, frequency=6.4 / S), rtol=10.0,
                                                  dtype="float64"))

    verdicts = {
        "front end": refine(error(enc, enc.out_type, lambda S: lambda g: image.render(g, S)), ladder,
                            level_of=image.cycles_per_pixel),
        "block": refine(error(block_minus_input(block), block.out_type,
                              lambda S: block_scene(block, torch.float64, size=S, seed=2, bandwidth=4.8)), ladder,
                        level_of=image.cycles_per_pixel),
    }
    for name, v in verdicts.items():
        print(f"refinement, {name}: {v.status}, slope {v.slope:.2f}, errors {[f'{e:.3g}' for e in v.errors]}")
        assert v.passed, f"{name}: {v.reason}"


@pytest.mark.parametrize("mutant, where", [("Encoder/image-plus-4px", "front end"),
                                           ("ResidualBlock:body.2/field-square-4px", "block")])
def test_negative_control_anisotropic_filter_fails_at_45_degrees_only(front_end, one_block_encoder, mutant, where):
    """The checks above with a C4-symmetric filter installed (eqcheck.mutants): still exact at the
    quarter turns, failed at 45 degrees, well above the correct stage's error on the same inputs."""
    from eqcheck.inputs import BandLimitedField
    from eqcheck.mutants import installed

    dtype = torch.float64
    if where == "front end":
        fn = copy.deepcopy(front_end).to(dtype)
        field = BandLimitedField.at_pixel_bandwidth(0.15, 64, batch=2, seed=1, offset=0.0)
        args = (fn, fn.out_type, lambda g: field.render(g, 64, dtype=dtype), dtype, FRONT_END_45_BOUND)
    else:
        block = residual_block(one_block_encoder, dtype)
        args = (block_minus_input(block), block.out_type, block_scene(block, dtype), dtype, BLOCK_45_BOUND)
    ok = band_check(*args, record=False)
    with installed(mutant) as handle:
        bad = band_check(*args, record=False)
    assert handle.stats["mutated"] > 0, handle.stats
    print(f"{mutant}: 45-degree error {odd_error(bad):.4g} vs correct {odd_error(ok):.4g} ({odd_error(bad) / odd_error(ok):.1f}x)")
    assert ok.status == "passed" and bad.status == "failed", eqcheck.format_result(bad)
    assert all(e.status == "passed" for e in bad.elements if e.exact), eqcheck.format_result(bad)
    assert odd_error(bad) > 2 * odd_error(ok)
