import numpy as np
import pytest

from eqhand.render import PinholeCamera, downsample_intrinsics, downsample_pixels, project_with_K
from eqhand.render.scene import block_mean


def test_intrinsics_centre_and_projection():
    cam = PinholeCamera(256, 384.0)
    K = cam.K
    assert K[0, 0] == K[1, 1] == 384.0 and K[0, 2] == K[1, 2] == 127.5
    assert np.allclose(cam.project(np.array([0.0, 0.0, 500.0])), [127.5, 127.5])
    p = np.array([[10.0, -20.0, 400.0]])
    assert np.allclose(cam.project(p), project_with_K(p, K))
    assert np.allclose(cam.project(p), [[127.5 + 9.6, 127.5 - 19.2]])  # x right, y down
    assert np.isclose(PinholeCamera.from_fov(100, 90.0).focal, 50.0)
    with pytest.raises(ValueError, match="integer >= 2"):
        PinholeCamera(1, 10.0)
    with pytest.raises(ValueError, match="positive"):
        PinholeCamera(8, -1.0)


def test_downsampling_keeps_block_centres():
    cam = PinholeCamera(64, 80.0)
    small = cam.downsampled(4)
    assert small.size == 16 and small.focal == 20.0 and small.centre == 7.5
    pts = np.random.default_rng(0).normal(size=(20, 3)) * [30, 30, 5] + [0, 0, 300]
    assert np.allclose(small.project(pts), downsample_pixels(cam.project(pts), 4))
    assert np.allclose(downsample_intrinsics(cam.K, 4), small.K)
    # pixel J of the small image is the mean of pixels 4J..4J+3: a linear ramp shows it
    ramp = np.tile(np.arange(64.0), (64, 1))[..., None]
    assert np.allclose(block_mean(ramp, 4)[0, :, 0], downsample_pixels(np.arange(0, 64, 4)[:, None] + 1.5, 1)[:, 0])
    with pytest.raises(ValueError, match="dividing"):
        cam.downsampled(3)
