import numpy as np
import pytest

from eqhand.hand import articulate, template
from eqhand.render import PinholeCamera, rasterize


def _square(z=100.0, half=20.0):
    v = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    return v, f


def test_square_covers_the_expected_pixels():
    cam = PinholeCamera(32, 50.0)
    v, f = _square()
    fr = rasterize(v, f, cam.K, 32)
    # the square spans +-10 px around the centre 15.5: columns/rows 6..25 (centres 5.5..25.5 inside)
    cols = np.nonzero(fr.mask.any(axis=0))[0]
    assert cols.min() == 6 and cols.max() == 25
    assert fr.mask.sum() == 20 * 20
    assert np.allclose(fr.bary[fr.mask].sum(axis=1), 1.0)
    assert np.allclose(fr.depth[fr.mask], 100.0)
    assert np.isinf(fr.depth[~fr.mask]).all() and (fr.face[~fr.mask] == -1).all()


def test_depth_test_keeps_the_nearest_and_perspective_correct_depth():
    cam = PinholeCamera(32, 50.0)
    v1, f1 = _square(z=100.0)
    v2, f2 = _square(z=80.0, half=8.0)
    v = np.concatenate([v1, v2])
    f = np.concatenate([f1, f2 + 4])
    fr = rasterize(v, f, cam.K, 32)
    centre = fr.face[15:17, 15:17]
    assert (centre >= 2).all()  # the near, small square wins
    # a slanted plane: depth interpolation must be perspective-correct (1/z linear in screen space)
    tilt = np.array([[-30, -30, 100.0], [30, -30, 200.0], [30, 30, 200.0], [-30, 30, 100.0]])
    fr = rasterize(tilt, f1, cam.K, 32)
    ys, xs = np.nonzero(fr.mask)
    for y, x in zip(ys[::37], xs[::37]):
        ray = np.array([(x - 15.5) / 50.0, (y - 15.5) / 50.0, 1.0])
        # plane through the corners: z = 150 + (100/60) x  ->  z = 150 / (1 - (100/60) * ray_x)
        z_true = 150.0 / (1 - (100.0 / 60.0) * ray[0])
        assert np.isclose(fr.depth[y, x], z_true, rtol=1e-9)


def test_back_face_culling_changes_nothing_on_the_closed_template():
    t = template()
    v, _ = articulate()
    v = v + [0, 90, 400.0]
    K = PinholeCamera(48, 70.0).K
    a = rasterize(v, t.faces, K, 48)
    b = rasterize(v, t.faces, K, 48, cull_back=True)
    assert np.array_equal(a.mask, b.mask)  # booleans from the same edge tests: culling removes no front face
    assert np.allclose(a.depth[a.mask], b.depth[b.mask])
    # culling really removes faces: with reversed winding it keeps the far side of the hand
    c = rasterize(v, t.faces[:, [0, 2, 1]], K, 48, cull_back=True)
    both = a.mask & c.mask
    assert (c.depth[both] >= a.depth[both] - 1e-9).all()
    assert (c.depth[both] - a.depth[both]).mean() > 5.0


def test_input_errors():
    K = PinholeCamera(8, 10.0).K
    with pytest.raises(ValueError, match=r"\(V, 3\)"):
        rasterize(np.zeros((3, 2)), np.zeros((1, 3), int), K, 8)
    with pytest.raises(ValueError, match="NaN"):
        rasterize(np.full((3, 3), np.nan), np.array([[0, 1, 2]]), K, 8)


def test_interpolated_vertex_depth_equals_the_z_buffer():
    t = template()
    v, _ = articulate()
    v = v + [0, 90, 400.0]
    fr = rasterize(v, t.faces, PinholeCamera(40, 60.0).K, 40)
    z = fr.interpolate(v[:, 2:3], t.faces, fill=np.inf)[..., 0]
    assert np.allclose(z[fr.mask], fr.depth[fr.mask]) and np.isinf(z[~fr.mask]).all()
