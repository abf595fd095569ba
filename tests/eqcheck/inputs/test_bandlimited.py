"""BandLimitedField: the rotated copy is sampled (exact), agrees with rot90 and with the
convention of ImageRotation, stays inside the disc, and bad arguments say what was expected."""

from __future__ import annotations

import math

import pytest
import torch

from eqcheck import C, SO2, ImageRotation
from eqcheck.errors import InvalidArgument
from eqcheck.inputs import BandLimitedField, pixel_coordinates
from eqcheck.actions.image import disc_mask


@pytest.mark.parametrize("kind", ["fourier", "blobs"])
@pytest.mark.parametrize("size", [9, 16, 17])
def test_quarter_turns_equal_rot90(kind, size):
    f = BandLimitedField(3, 5.0, kind=kind, batch=2, seed=1)
    x = f.render(None, size)
    for k in (1, 2, 3):
        g = C(4).element(index=k)
        torch.testing.assert_close(f.render(g, size), torch.rot90(x, k, dims=(-2, -1)), atol=1e-12, rtol=0)


def test_45_degrees_matches_interpolation_to_its_error_and_composes_exactly():
    """The sampled 45-degree copy is what bilinear interpolation approximates (same sense of
    rotation: the difference is small and shrinks with the bandwidth), and g.(h.x) = (gh).x holds
    exactly for the field, which no interpolation gives."""
    G = C(8)
    g = G.element(index=1)
    rot = ImageRotation(G)
    errs = []
    for bw in (8.0, 2.0):
        f = BandLimitedField(1, bw, seed=2)
        exact = f.render(g, 64)
        errs.append(float((rot(g, f.render(None, 64)) - exact).norm() / exact.norm()))
    assert errs[1] < errs[0] < 0.2, errs
    f = BandLimitedField(1, 4.0, seed=3)
    assert torch.allclose(f.render(G.element(index=3), 33), torch.rot90(f.render(g, 33), 1, dims=(-2, -1)), atol=1e-12)
    wrong_sense = f.render(G.element(index=7), 64)
    assert float((rot(g, f.render(None, 64)) - wrong_sense).norm()) > 3 * float((rot(g, f.render(None, 64)) - f.render(g, 64)).norm())


def test_field_lives_inside_the_disc_and_bandwidth_in_pixels():
    f = BandLimitedField.at_pixel_bandwidth(0.1, 64, channels=2, radius=0.9, seed=4)
    assert math.isclose(f.cycles_per_pixel(64), 0.1) and math.isclose(f.bandwidth, 3.2)
    x = f.render(SO2().element(degrees=30), 64)
    assert x.shape == (1, 2, 64, 64) and x.dtype == torch.float64
    assert float(x[..., ~disc_mask(64)].abs().max()) == 0.0  # exact by construction: the window is 0 there
    assert f.render(None, 8, dtype=torch.float32).dtype == torch.float32


def test_pixel_coordinates_y_up_centre():
    p = pixel_coordinates(3)
    assert p[1, 1].tolist() == [0.0, 0.0]
    assert p[0, 2].tolist() == pytest.approx([2 / 3, 2 / 3])  # top right: x > 0, y > 0


@pytest.mark.parametrize("kwargs, match", [
    (dict(channels=0), "channels must be a positive int"),
    (dict(bandwidth=-1.0), "bandwidth must be a positive"),
    (dict(radius=1.5), "radius must be in"),
    (dict(kind="noise"), "kind"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(InvalidArgument, match=match):
        BandLimitedField(**kwargs)
    with pytest.raises(InvalidArgument, match="size must be a positive int"):
        pixel_coordinates(0)
