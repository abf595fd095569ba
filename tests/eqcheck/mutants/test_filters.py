"""The anisotropic filters of eqcheck.mutants.filters: C4-symmetric stencils, isotropic to second
order, anisotropic at fourth order (measured, not assumed)."""

from __future__ import annotations

import doctest
import math

import pytest
import torch

import eqcheck.mutants.filters as F
from eqcheck.errors import InvalidArgument


def test_doctest():
    r = doctest.testmod(F)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("shape", F.SHAPES)
@pytest.mark.parametrize("r", [1, 2, 4])
def test_stencils_are_c4_symmetric_with_isotropic_second_moments(shape, r):
    k = F.stencil(shape, r)
    assert k.shape == (2 * r + 1, 2 * r + 1) and float(k.sum()) == pytest.approx(1.0, abs=1e-15)
    for q in (1, 2, 3):
        assert torch.equal(torch.rot90(k, q), k)  # exact by construction: the mask is symmetric, equal weights
    i = torch.arange(-r, r + 1, dtype=torch.float64)
    I, J = torch.meshgrid(i, i, indexing="ij")
    m2 = torch.tensor([[(k * I * I).sum(), (k * I * J).sum()], [(k * J * I).sum(), (k * J * J).sum()]])
    assert torch.allclose(m2, m2[0, 0] * torch.eye(2, dtype=torch.float64), atol=1e-14)  # isotropic to second order


@pytest.mark.parametrize("shape", F.SHAPES)
def test_anisotropy_is_of_fourth_order_then_of_order_one(shape):
    """|H(k, 0) - H(k, 45)| ~ (k r)^4 for small k r: halving k divides it by ~16; at k r = 0.5 it
    is a few percent or more."""
    r = 4
    small, half = F.anisotropy(shape, r, 0.02 / r), F.anisotropy(shape, r, 0.01 / r)
    assert 12 < small / half < 20, (shape, small, half)
    assert F.anisotropy(shape, r, 0.5 / r) > 0.03


def test_radii_and_errors():
    assert F.radius_for("fixed", 17) == F.radius_for("fixed", 256) == F.FIXED_RADIUS
    assert F.radius_for("relative", 64) == 8 and F.radius_for("relative", 4) == 1
    with pytest.raises(InvalidArgument, match="radius must be an int >= 1"):
        F.stencil("plus", 0)
    with pytest.raises(InvalidArgument, match="shape"):
        F.stencil("circle", 2)
    with pytest.raises(InvalidArgument, match="scale"):
        F.radius_for("huge", 8)
    with pytest.raises(InvalidArgument, match=r"\(\.\.\., H, W\)"):
        F.anisotropic_filter(torch.ones(3), "plus", 1)


def test_the_filter_mixes_half_and_keeps_constants_inside():
    x = torch.ones(1, 1, 21, 21, dtype=torch.float64)
    y = F.anisotropic_filter(x, "square", 2)
    assert float(y[0, 0, 10, 10]) == pytest.approx(1.0, abs=1e-15)  # a mean of ones, computed
    assert float(y[0, 0, 0, 0]) == pytest.approx(0.5 + 0.5 * 9 / 25, abs=1e-15)  # zero padding at the corner
    assert math.isclose(F.MIX, 0.5)


@pytest.mark.parametrize("shape", F.SHAPES)
def test_large_stencils_by_fft_match_the_direct_convolution(shape):
    """Above DIRECT_TAPS taps the filter runs by the FFT (a direct convolution of a 65x65 stencil on a
    256 px field would unfold 70 GB); on a stencil small enough for both, the two agree to rounding."""
    x = torch.rand(3, 2, 20, 20, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    k = F.stencil(shape, 5)
    flat = x.reshape(-1, 1, 20, 20)
    direct = torch.nn.functional.conv2d(flat, k[None, None], padding=5)
    assert torch.allclose(F._fft_filter(flat, k, 5), direct, atol=1e-14)
    big = torch.rand(1, 1, 256, 256, dtype=torch.float32)
    y = F.anisotropic_filter(big, shape, 32)
    assert y.shape == big.shape and y.dtype == torch.float32
    turned = F.anisotropic_filter(torch.rot90(big, 1, (-2, -1)), shape, 32)
    assert torch.allclose(turned, torch.rot90(y, 1, (-2, -1)), atol=1e-5)
