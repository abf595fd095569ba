import numpy as np
import pytest

from eqhand.hand import template
from eqhand.render import SKIN_TONES, Lighting, lambertian, sample_lighting, skin_albedo, vertex_normals
from eqhand.render.backgrounds import KINDS, Background, sample_background
from eqhand.render.scene import block_mean


def test_lambertian_law():
    n = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [np.sqrt(0.5), 0.0, -np.sqrt(0.5)]])
    albedo = np.full((3, 3), 0.8)
    out = lambertian(n, albedo, Lighting.frontal(ambient=0.2, intensity=0.7))
    assert np.allclose(out[:, 0], [0.8 * 0.9, 0.8 * 0.2, 0.8 * (0.2 + 0.7 * np.sqrt(0.5))])
    with pytest.raises(ValueError, match="unit"):
        Lighting(0.2, np.array([[0, 0, -2.0]]), np.array([1.0]), np.ones((1, 3)))


def test_lights_rotate_with_the_scene():
    light = sample_lighting(np.random.default_rng(3))
    r = light.rotated(90)
    # exact by construction: sign flips and coordinate swaps, no rounding
    assert np.array_equal(r.directions[:, 0], light.directions[:, 1])
    # exact by construction: sign flips and coordinate swaps, no rounding
    assert np.array_equal(r.directions[:, 1], -light.directions[:, 0])


def test_template_normals_point_outward_and_skin():
    t = template()
    v = t.rest_vertices()
    n = vertex_normals(v, t.faces)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    lo, hi = t.parts["palm"]
    c = v[lo:hi].mean(axis=0)
    outward = np.einsum("ij,ij->i", n[lo:hi], v[lo:hi] - c)
    assert (outward > 0).mean() > 0.9
    alb = skin_albedo(t.regions, SKIN_TONES[3])
    assert alb.shape == (954, 3) and 0 <= alb.min() and alb.max() <= 1
    assert len(np.unique(alb, axis=0)) == 3  # dorsal, palmar and nail tones


def test_backgrounds_and_block_mean():
    rng = np.random.default_rng(4)
    for kind in KINDS:
        bg = sample_background(rng, (kind,))
        img = bg.render(20)
        assert img.shape == (20, 20, 3) and 0 <= img.min() and img.max() <= 1
        if kind != "flat":
            assert img.std() > 0.005
    with pytest.raises(ValueError, match="unknown background"):
        Background("stars")
    x = rng.uniform(size=(8, 8, 3))
    m = block_mean(x, 2)
    assert np.allclose(m, x.reshape(4, 2, 4, 2, 3).mean(axis=(1, 3)))
    # the mean of the same four values summed in another order: equal to rounding, not bit for bit
    assert np.allclose(block_mean(np.rot90(x, 1, axes=(0, 1)), 2), np.rot90(m, 1, axes=(0, 1)), rtol=0, atol=1e-15)
