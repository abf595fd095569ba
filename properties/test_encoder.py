"""Encoder: image rotation on Z^2 -> C8 regular-field action on the latent grid.

``E(rot_ccw(x, g)) == rho_reg(g) . E(x)`` (fibre permutation and spatial rotation of the latent):
exact for the C4 elements (pixel permutations), approximate for the odd multiples of 45 degrees.
"""

from __future__ import annotations


import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

import eqcheck
from eqcheck import C, FieldTypeAction, ImageRotation
from eqcheck.collect import record_entry
from eqcheck.strategies import exact_elements

pytestmark = pytest.mark.equivariance

C8 = C(8)
IMAGE = ImageRotation(C8)
IMAGE_DISC = ImageRotation(C8, mask="circle")

#: The documented bound of the encoder's 45-degree error: relative Frobenius error of the latent
#: fields, smooth 64 px images, circular mask, a 2-block encoder (16x16 latent; the full model's
#: 1x1-2x2 latent grids cannot be rotated by 45 degrees meaningfully). Measured 0.33 with seed 3
#: on the untrained encoder. Rotations by 45 degrees interpolate the input, so this bounds gross
#: breakage, not rounding.
ENCODER_45_BOUND = 0.45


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


def test_encoder_45_degrees_bounded(shallow_encoder, smooth_images):
    x = smooth_images(2, 64, seed=3)
    r = eqcheck.check_equivariance(
        shallow_encoder, x, IMAGE_DISC, FieldTypeAction(shallow_encoder.out_type, mask="circle"),
        elements=[1, 3, 5, 7], approx_rtol=ENCODER_45_BOUND,
        model="EMLP", stage="encoder", name="encoder: image -> C8 regular fields (45-degree elements)",
    )
    worst = max(e.rel_norm for e in r.elements)
    assert r.status == "passed", eqcheck.format_result(r)
    assert worst > 1e-3, "a 45-degree rotation interpolates: an error at rounding level means the check did not rotate"


def test_encoder_error_versus_angle(shallow_encoder, smooth_images):
    """The curve for the report, over every angle: the group-pooled (C8-invariant) latent
    ``max_g f(x)[g]`` of a rotated image against the rotated group-pooled latent. Rounding at
    multiples of 90 degrees, interpolation error between."""
    from eqcheck import SO2

    so2 = SO2()
    rot = ImageRotation(so2, mask="circle")
    x = rot.mask(smooth_images(1, 64, seed=4))  # a disc-supported input: masking commutes with rotation
    n = shallow_encoder.out_type.size

    def pooled(img):
        z = shallow_encoder(img).tensor
        return z.view(z.shape[0], n // 8, 8, *z.shape[-2:]).amax(dim=2)

    angles = list(range(0, 361, 5))
    errors = []
    with torch.no_grad():
        base = pooled(x)
        for a in angles:
            g = so2.element(degrees=a)
            lhs, rhs = rot.mask(pooled(rot(g, x))), rot(g, base)
            errors.append(float((lhs - rhs).norm() / rhs.norm()))
    exact = [e for a, e in zip(angles, errors) if a % 90 == 0]
    between = [e for a, e in zip(angles, errors) if a % 45 != 0]
    assert max(exact) < 1e-5, exact
    assert min(between) > 1e-3, "off the grid the rotation interpolates; rounding-level error means nothing rotated"
    record_entry("curves", {
        "name": "encoder (group-pooled latent) error vs angle", "model": "EMLP", "stage": "encoder",
        "dtype": "float32", "angles_deg": angles, "rel_error": errors,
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
