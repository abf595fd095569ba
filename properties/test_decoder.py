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
from eqcheck.strategies import elements

pytestmark = pytest.mark.equivariance

G = SO3()
ROT = PointsRotation(G)


@pytest.fixture(scope="module")
def decoder(emlp_model):
    return emlp_model.decoder


@given(g=elements(G), seed=st.integers(0, 2**16))
def test_decoder_commutes_with_so3(decoder, g, seed):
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
