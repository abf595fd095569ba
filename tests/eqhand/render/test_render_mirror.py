"""The mirror identity behind left hands (eqhand.hand.handedness):

    render(scene.mirrored()) ~= fliplr(render(scene))

with a centred principal point, to rounding (the edge functions of a mirrored triangle are the
negated ones of the original, evaluated in another order, so barycentrics agree to a few ulps, not
bit for bit). Negative controls: an off-centre principal point, a background or lights left
unmirrored, and the winding left unreversed (back-face culling then shows the far side, lit from inside).
"""

import numpy as np
import pytest

from eqhand.data.synthetic import SynthConfig, _state
from eqhand.render import Scene, render
from eqhand.render.rasterizer import rasterize


def _scene(size, index, background):
    cfg = SynthConfig(size=size, background_kinds=(background,))
    up, theta = _state(0, "train", index, cfg)
    return up.scene.rotated(theta), cfg.camera()


@pytest.mark.parametrize("size,index,background", [(31, 0, "texture"), (32, 1, "noise"), (48, 3, "flat")])
def test_mirrored_scene_renders_the_flipped_image(size, index, background):
    scene, cam = _scene(size, index, background)
    base = render(scene, cam)
    mir = render(scene.mirrored(), cam)
    flipped = base.image[:, ::-1]
    assert 0.05 < base.mask.mean() < 0.95
    # silhouettes: equal except where a pixel centre lies on an edge to rounding
    assert (mir.mask != base.mask[:, ::-1]).sum() <= 2
    both = mir.mask & base.mask[:, ::-1]
    assert np.abs(mir.image[both] - flipped[both]).max() < 1e-9
    # background pixels: exact by construction (the mirrored background is the flipped one, pixel for pixel)
    assert np.abs(mir.image[~mir.mask & ~base.mask[:, ::-1]] - flipped[~mir.mask & ~base.mask[:, ::-1]]).max() == 0.0
    # twice mirrored is the scene itself
    twice = scene.mirrored().mirrored()
    # exact by construction: sign flips and coordinate swaps, no rounding
    assert np.array_equal(twice.vertices, scene.vertices) and np.array_equal(twice.faces, scene.faces)


def test_mirror_commutes_with_quarter_turns_the_other_way():
    scene, cam = _scene(32, 2, "texture")
    a = render(scene.mirrored().rotated(90), cam)
    b = render(scene.rotated(-90).mirrored(), cam)
    # exact by construction: mirrors and quarter turns permute coordinates and flip signs, so the same geometry is rasterised
    assert np.array_equal(a.mask, b.mask)
    assert np.abs(a.image - b.image).max() < 1e-9


def test_negative_controls():
    scene, cam = _scene(32, 1, "noise")
    base = render(scene, cam)
    flipped = base.image[:, ::-1]
    m = scene.mirrored()
    stale_bg = render(Scene(m.vertices, m.faces, m.albedo, m.lighting, scene.background), cam)
    stale_lights = render(Scene(m.vertices, m.faces, m.albedo, scene.lighting, m.background), cam)
    for wrong in (stale_bg, stale_lights):
        assert (np.abs(wrong.image - flipped) > 1e-3).any(axis=-1).sum() > 20
    unreversed = render(Scene(m.vertices, scene.faces, m.albedo, m.lighting, m.background), cam)
    # the culling keeps the far side and the normals point inward: the hand is drawn wrong
    assert (np.abs(unreversed.image - flipped) > 1e-3).any(axis=-1).sum() > 20
    K = cam.K.copy()
    K[0, 2] += 3.0
    m0 = rasterize(scene.vertices, scene.faces, K, 32).mask
    m1 = rasterize(m.vertices, m.faces, K, 32).mask
    assert (m1 != m0[:, ::-1]).sum() > 20
