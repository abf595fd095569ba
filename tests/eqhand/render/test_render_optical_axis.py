import numpy as np
import torch

from eqhand.render import rotate_image, rotate_pixels, rotate_points, rz_deg


def test_rz_is_exact_at_quarter_turns_and_matches_the_convention():
    # exact by construction: rz_deg special-cases the quarter turns
    assert np.array_equal(rz_deg(90), [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    assert np.array_equal(rz_deg(-90) @ rz_deg(90), np.eye(3))  # exact by construction: products of 0 and +-1
    p = np.random.default_rng(0).normal(size=(10, 3))
    for deg in (90, 180, 270, -90, 30.0, 45.0):
        assert np.allclose(rotate_points(p, deg), p @ rz_deg(-deg).T)
    p32 = p.astype(np.float32)
    assert rotate_points(p32, 90).dtype == np.float32
    # exact by construction: at quarter turns rz_deg is a signed permutation, so pixel centres map onto pixel centres
    assert np.array_equal(rotate_points(rotate_points(p32, 90), 270), p32)


def test_image_rotation_is_counter_clockwise_like_torch_rot90():
    img = np.zeros((1, 5, 5))
    img[0, 0, 4] = 1.0  # top-right corner
    r = rotate_image(img, 90)
    assert r[0, 0, 0] == 1.0  # counter-clockwise: top-right -> top-left
    # exact by construction: rot90 and flips move pixels, no arithmetic
    assert np.array_equal(r, torch.rot90(torch.from_numpy(img), 1, dims=(-2, -1)).numpy())
    # the interpolated path agrees with rot90 at (almost) 90 degrees: same direction and centre
    x = np.random.default_rng(1).uniform(size=(2, 9, 9))
    near = rotate_image(x, 90.0 + 1e-9, order=1)
    inner = (slice(None), slice(1, -1), slice(1, -1))  # border pixels fall a hair outside: fill
    assert np.allclose(near[inner], np.rot90(x, 1, axes=(-2, -1))[inner], atol=1e-6)
    hwc = np.moveaxis(x, 0, -1)
    assert np.allclose(rotate_image(hwc, 90.0 + 1e-9, channels_last=True), np.moveaxis(near, 0, -1))


def test_pixels_move_with_the_image():
    size = 7
    for (u, v) in [(0, 0), (6, 1), (3, 3), (2, 5)]:
        img = np.zeros((size, size))
        img[v, u] = 1.0
        for k in (1, 2, 3):
            vv, uu = np.argwhere(np.rot90(img, k) == 1.0)[0]
            assert np.allclose(rotate_pixels(np.array([u, v], float), 90 * k, size), [uu, vv])
