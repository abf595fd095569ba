"""THE rotation-convention test (docs/CONVENTIONS.md), which the model's end-to-end suite relies on:

    render(mesh @ Rz(-k 90deg).T) == torch.rot90(render(mesh), k, dims=(-2, -1))

pixel for pixel (bit for bit: 0 pixels differ), for odd and even sizes, with the background and
non-symmetric lights rotating with the scene. At 45 degrees it can only hold approximately: the
difference to an interpolated rotation is measured and bounded.
"""

import numpy as np
import pytest
import torch

from eqhand.data.synthetic import SynthConfig, _state
from eqhand.render import Background, PinholeCamera, Scene, render, rotate_image
from eqhand.render.rasterizer import rasterize


def _scene(size: int, index: int, background: str):
    cfg = SynthConfig(size=size, background_kinds=(background,))
    up, theta = _state(0, "train", index, cfg)
    return up.scene.rotated(theta), cfg.camera()


CASES = [(31, 0, "texture"), (32, 1, "noise"), (33, 2, "flat"), (48, 3, "texture")]


@pytest.mark.parametrize("size,index,background", CASES)
@pytest.mark.parametrize("supersample", [1, 2])
def test_quarter_turns_are_exact(size, index, background, supersample):
    scene, cam = _scene(size, index, background)
    assert np.abs(scene.lighting.directions[:, :2]).max() > 0.05  # lights off the optical axis
    base = render(scene, cam, supersample=supersample)
    assert 0.05 < base.mask.mean() < 0.95
    assert base.chw().shape == (3, size, size) and base.chw().dtype == np.float32
    img = torch.from_numpy(base.image.transpose(2, 0, 1).copy())
    for k in (1, 2, 3):
        turned = render(scene.rotated(90 * k), cam, supersample=supersample)
        expect = torch.rot90(img, k, dims=(-2, -1)).numpy().transpose(1, 2, 0)
        differing = int((turned.image != expect).any(axis=-1).sum())
        assert differing == 0, f"{differing} pixels differ at k={k}"
        # exact by construction: at quarter turns rz_deg is a signed permutation, so pixel centres map onto pixel centres
        assert np.array_equal(turned.mask, np.rot90(base.mask, k))


def _differing(a, b):
    return int((np.abs(a.image - b.image) > 1e-6).any(axis=-1).sum())


def test_negative_control_wrong_sign():
    scene, cam = _scene(32, 1, "noise")
    base = render(scene, cam)
    wrong = render(scene.rotated(-90), cam)  # points by Rz(+90): the opposite sign
    assert (wrong.mask != np.rot90(base.mask, 1)).sum() > 20
    assert _differing(wrong, render(scene.rotated(90), cam)) > 20


def test_negative_control_lights_and_background_must_rotate():
    scene, cam = _scene(32, 0, "texture")
    base = render(scene, cam)
    turned = scene.rotated(90)
    stale_lights = Scene(turned.vertices, scene.faces, scene.albedo, scene.lighting, turned.background)
    stale_bg = Scene(turned.vertices, scene.faces, scene.albedo, turned.lighting, scene.background)
    expect = np.rot90(base.image, 1, axes=(0, 1))
    a, b = render(stale_lights, cam), render(stale_bg, cam)
    # exact by construction: at quarter turns rz_deg is a signed permutation, so pixel centres map onto pixel centres
    assert np.array_equal(a.mask, np.rot90(base.mask))  # geometry alone is still right
    assert (np.abs(a.image - expect) > 1e-3).any(axis=-1).sum() > 20
    assert (np.abs(b.image - expect) > 1e-3).any(axis=-1).sum() > 20


def test_negative_control_off_centre_principal_point():
    scene, cam = _scene(33, 2, "flat")
    K = cam.K.copy()
    K[0, 2] += 3.0  # principal point 3 px right of the centre
    m0 = rasterize(scene.vertices, scene.faces, K, 33).mask
    m1 = rasterize(scene.rotated(90).vertices, scene.faces, K, 33).mask
    assert (m1 != np.rot90(m0)).sum() > 20


def test_45_degrees_is_close_to_an_interpolated_rotation_but_not_exact():
    size = 64
    scene, cam = _scene(size, 4, "noise")
    base = render(scene, cam, supersample=2)
    r45 = render(scene.rotated(45), cam, supersample=2)
    interp = rotate_image(base.image, 45, channels_last=True, order=1)
    c = (size - 1) / 2
    yy, xx = np.mgrid[:size, :size]
    disc = (yy - c) ** 2 + (xx - c) ** 2 <= (0.45 * size) ** 2
    diff = np.abs(r45.image - interp).max(axis=-1)[disc]
    mask_interp = rotate_image(base.mask.astype(float), 45, order=1) >= 0.5
    iou = (r45.mask & mask_interp)[disc].sum() / (r45.mask | mask_interp)[disc].sum()
    wrong = rotate_image(base.image, -45, channels_last=True, order=1)
    wrong_diff = np.abs(r45.image - wrong).max(axis=-1)[disc]
    print(f"\n45 deg at {size}px: mean |diff| {diff.mean():.4f}, {100 * (diff > 2 / 255).mean():.1f}% of the "
          f"disc's pixels differ by > 2/255, max {diff.max():.3f}, mask IoU {iou:.3f}; "
          f"against -45 deg: mean {wrong_diff.mean():.4f}")
    assert diff.mean() > 1e-4  # interpolation is not exact
    assert diff.mean() < 0.03 and iou > 0.9
    assert wrong_diff.mean() > 3 * diff.mean()  # negative control: the wrong direction is far off


def test_background_alone_rotates_exactly():
    bg = Background("texture", {"colour_a": (0.2, 0.3, 0.4), "colour_b": (0.8, 0.5, 0.1),
                                "grating": (5.0, 2.0, -3.0, 7.0, 0.3, 1.1, 6.0), "waves": [(2.0, 1.0, 0.5, 0.05)]})
    for size in (16, 17):
        img = bg.render(size)
        for k in (1, 2, 3):
            # exact by construction: at quarter turns rz_deg is a signed permutation, so pixel centres map onto pixel centres
            assert np.array_equal(bg.rotated(90 * k).render(size), np.rot90(img, k, axes=(0, 1)))
        assert not np.array_equal(bg.rotated(-90).render(size), np.rot90(img, 1, axes=(0, 1)))
    cam = PinholeCamera(16, 20.0)
    assert cam.centre == 7.5


@pytest.mark.slow
@pytest.mark.parametrize("size", [255, 256])
def test_quarter_turns_are_exact_at_full_size(size):
    """The thorough version: 12 validation hands at full size, all three quarter turns, 0 pixels."""
    cfg = SynthConfig(size=size)
    for index in range(12):
        up, theta = _state(0, "val", index, cfg)
        scene = up.scene.rotated(theta)
        base = render(scene, cfg.camera(), supersample=1 + index % 2)
        for k in (1, 2, 3):
            turned = render(scene.rotated(90 * k), cfg.camera(), supersample=1 + index % 2)
            # exact by construction: at quarter turns rz_deg is a signed permutation, so pixel centres map onto pixel centres
            assert np.array_equal(turned.image, np.rot90(base.image, k, axes=(0, 1)))
            # exact by construction: at quarter turns rz_deg is a signed permutation, so pixel centres map onto pixel centres
            assert np.array_equal(turned.mask, np.rot90(base.mask, k))
