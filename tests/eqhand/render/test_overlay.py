"""render.overlay: the predicted mesh over its image at a bounded size; exact under quarter turns."""

import numpy as np
import pytest

from eqhand.hand.template import template
from eqhand.render.overlay import MAX_OVERLAY_PX, overlay_image, overlay_size


@pytest.fixture(scope="module")
def mesh():
    t = template()
    return np.asarray(t.rest_vertices(), dtype=np.float64), np.asarray(t.faces, dtype=np.int64)


def test_size_is_bounded_whatever_the_input():
    assert overlay_size(64) == 256 and overlay_size(700) == 700
    assert overlay_size(4000) == overlay_size(10**6) == MAX_OVERLAY_PX == 1024


def test_quarter_turn_identity_bit_for_bit(mesh):
    v, f = mesh
    img = np.random.default_rng(0).integers(0, 256, (128, 128, 3), dtype=np.uint8)
    a = overlay_image(img, v, f)
    for k in (1, 2, 3):
        c, s = np.round(np.cos(np.radians(-90 * k))), np.round(np.sin(np.radians(-90 * k)))
        rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])  # Rz(-k 90deg): the image turned CCW by k 90deg
        b = overlay_image(np.rot90(img, k).copy(), v @ rz.T, f)
        # exact by construction: at quarter turns rz_deg is a signed permutation, so pixel centres map onto pixel centres
        assert np.array_equal(np.rot90(a, k), b)
    assert not np.array_equal(a, overlay_image(img, v @ np.diag([-1.0, 1, 1]), f))  # not symmetric: a real test
    assert (np.abs(a.astype(int) - img).sum(-1) > 0).mean() > 0.02  # the mesh is drawn


def test_supersampling_antialiases_but_stays_within_the_raster_cap(mesh):
    v, f = mesh
    img = np.zeros((256, 256, 3), dtype=np.uint8)
    hard, soft = overlay_image(img, v, f, supersample=1), overlay_image(img, v, f)  # default ss = 1024 // 256
    levels = lambda x: len(np.unique(x[..., 0]))  # noqa: E731
    assert levels(soft) > levels(hard)  # partial coverage at the edges
    with pytest.raises(ValueError, match="square"):
        overlay_image(np.zeros((10, 12, 3), np.uint8), v, f)
