"""The encoder's isotropy at 45 degrees: C4-symmetric, non-isotropic linear filters are caught.

``E(rot(x, g)) == rho_reg(g) . E(x)`` at all eight C8 elements, checked where a filter that the
quarter turns map onto itself (plus-shaped, square, diamond stencils: eqcheck.mutants.filters)
would break it. Such a filter is exact at 90 degrees and isotropic to second order in ``|k| r``;
its 45-degree break is of fourth order, so the checks of properties/test_encoder.py miss it (why,
with the figures: docs/MUTANTS.md, "Anisotropic filters"). Here:

* the stage that would hold it, alone: the encoder's front end without pooling (whose own
  45-degree error, 2-3 %, would hide a fourth-order defect), one residual block without its skip;
* zero-mean band-limited inputs whose energy lies at 0.08-0.15 cycles/px, where ``|k| r`` of a
  4-pixel stencil is 0.3-0.6;
* the band-pass angular moment at 0.1 cycles/px (eqcheck.inputs.summaries), which sees the
  output's structure at that scale instead of averaging it out;
* a refinement ladder (64, 128, 256 px of one continuous field) on which a correct stage's error
  falls and a filter whose radius is a fixed share of the grid plateaus.
"""

from __future__ import annotations

import copy

import pytest
import torch

import eqcheck
from eqcheck import C, FieldTypeAction

pytestmark = pytest.mark.equivariance

C8 = C(8)


def odd_error(result):
    return max(e.rel_norm for e in result.elements if not e.exact)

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
        return lambda S: odd_error(check_rendered(fn, render_at(S), fa, [1, 3], group=C8, record=False,
                                                  summary=AngularMoment(fa, 1, frequency=6.4 / S), rtol=10.0))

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
