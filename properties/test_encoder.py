"""Encoder: image rotation on Z^2 -> C8 regular-field action on the latent grid.

``E(rot_ccw(x, g)) == rho_reg(g) . E(x)`` (fibre permutation and spatial rotation of the latent):
exact for the C4 elements (pixel permutations), approximate for the odd multiples of 45 degrees.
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

