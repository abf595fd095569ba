"""Decoder: SO(3)-equivariant EMLP from k points to the 954 mesh vertices.

``D(x Q^T) == D(x) Q^T`` for every rotation Q in SO(3) (random rotations, not only about z).
"""

from __future__ import annotations

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

import eqcheck
from eqcheck import SO3, PointsRotation
from eqcheck.strategies import generic_elements, with_special_examples

pytestmark = pytest.mark.equivariance

G = SO3()
ROT = PointsRotation(G)


@pytest.fixture(scope="module")
def decoder(emlp_model):
    return emlp_model.decoder



@with_special_examples(G, seed=0)
@given(g=generic_elements(G), seed=st.integers(0, 2**16))
def test_decoder_commutes_with_so3(decoder, g, seed):
    """Every example draws a Haar-random rotation (away from the axis quarter turns, which a
    component-wise defect commutes with); the special elements run as @example on top."""
    x = torch.randn(2, decoder.in_points, 3, generator=torch.Generator().manual_seed(seed))
    eqcheck.assert_equivariant(decoder, x, ROT, ROT, elements=[g], model="EMLP", stage="decoder",
                               name="decoder: k V -> 954 V (SO(3))")


def test_decoder_haar_sample_and_precision(decoder):
    x = torch.randn(2, decoder.in_points, 3, generator=torch.Generator().manual_seed(0))
    r = eqcheck.check_equivariance(decoder, x, ROT, ROT, n_samples=16, seed=0, precision=True,
                                   model="EMLP", stage="decoder", name="decoder: Haar SO(3), float32 vs float64")
    assert r.status == "passed", eqcheck.format_result(r)
    assert r.precision is not None and r.precision.verdict == "rounding", r.precision


def test_negative_control_fixed_template_offset_fails(decoder):
    """A decoder that adds a fixed template vector field (what an SO(3)-equivariant V -> V map
    cannot do) is not equivariant: the check must fail for generic rotations."""
    template = torch.randn(decoder.out_points, 3, generator=torch.Generator().manual_seed(1))

    def with_template(x):
        return decoder(x) + template

    x = torch.randn(1, decoder.in_points, 3, generator=torch.Generator().manual_seed(2))
    r = eqcheck.check_equivariance(with_template, x, ROT, ROT, n_samples=4, seed=0, record=False)
    assert r.status == "failed" and max(e.rel_max for e in r.elements) > 1e-2, eqcheck.format_result(r)


def test_negative_control_cubic_term_fails_at_generic_rotations(decoder):
    """``D(x) + 0.001 s (y / s)^3`` on x (s the output's RMS): a coordinate-dependent term that
    commutes with the half turns and is invisible at the identity; at generic rotations the check
    must see it (the fast profile once drew only special elements, and this passed)."""

    def cubic(x):
        y = decoder(x)
        s = y.pow(2).mean().sqrt()
        return torch.cat([y[..., :1] + 1e-3 * s * (y[..., 1:2] / s) ** 3, y[..., 1:]], dim=-1)

    x = torch.randn(2, decoder.in_points, 3, generator=torch.Generator().manual_seed(3))
    gs = G.sample(4, generator=5)
    ok = eqcheck.check_equivariance(decoder, x, ROT, ROT, elements=gs, record=False)
    bad = eqcheck.check_equivariance(cubic, x, ROT, ROT, elements=gs, record=False)
    worst_ok = max(e.rel_max for e in ok.elements)
    worst_bad = min(e.rel_max for e in bad.elements)
    print(f"decoder cubic term: rel_max {worst_bad:.3g} vs correct {worst_ok:.3g} ({worst_bad / worst_ok:.0f}x)")
    assert ok.status == "passed" and bad.status == "failed", eqcheck.format_result(bad)
