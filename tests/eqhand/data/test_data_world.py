"""The named synthetic worlds (eqhand.data.world): the default world draws nothing (its bytes are the
generator's as before), ``realcrops`` draws each knob in its documented range, keeps the labels on
the 954-vertex hand (the forearm is scenery), and keeps the rotated copies exact."""

import numpy as np
import pytest

from eqhand.data.synthetic import SynthConfig, _state, generate_sample, generate_val_family, rotate_record
from eqhand.data.world import apply_sensor, draw_world
from eqhand.hand.handedness import chirality
from eqhand.render import Scene, render
from eqhand.render.backgrounds import Background, sample_background
from eqhand.render.forearm import forearm_mesh

RC = SynthConfig.named("realcrops", size=64)


def test_default_world_draws_nothing_and_realcrops_draws_in_range():
    assert draw_world("default", 0, 0, 3) is None
    d = [draw_world("realcrops", 0, 0, i) for i in range(200)]
    f = np.array([x.focal_256 for x in d])
    assert 440 <= f.min() and f.max() <= 600 and abs(f.mean() - 520) < 15
    assert 0.5 < np.mean([x.forearm for x in d]) < 1.0
    with pytest.raises(ValueError, match="world"):
        SynthConfig(world="mars")


def test_realcrops_samples_cameras_depths_proportions_and_labels():
    depths, mcp_default, mcp_rc = [], [], []
    for i in range(8):
        r = generate_sample(0, i, RC)
        assert r["vertices"].shape == (954, 3)  # the forearm is not labelled
        assert r["K"][0, 0] == r["K"][1, 1] and r["K"][0, 2] == r["K"][1, 2] == 31.5
        assert 440 * 64 / 256 - 1e-3 <= r["K"][0, 0] <= 600 * 64 / 256 + 1e-3
        assert chirality(r["joints3d"]) == (-1 if r["is_left"] else 1)
        depths.append(float(r["root"][2]))
        mcp_rc.append(np.linalg.norm(r["joints3d"][9]))
        mcp_default.append(np.linalg.norm(generate_sample(0, i, SynthConfig(size=64))["joints3d"][9]))
    closer = np.array(mcp_default) - np.array(mcp_rc)
    assert 5.0 < closer.min() and closer.max() < 15.0  # the middle knuckle 6-14 mm closer to the wrist
    assert np.mean(depths) > 380  # deeper than the default world's ~346 mm


def test_mask_is_the_hand_only_and_rotations_stay_exact():
    i = next(i for i in range(30) if draw_world("realcrops", 0, 1, i).forearm)
    up, theta = _state(0, "val", i, RC)
    assert len(up.scene.faces) > 1904  # a forearm was drawn
    hand_only = render(Scene(up.scene.vertices[:954], up.scene.faces[:1904], up.scene.albedo[:954],
                             up.scene.lighting, up.scene.background).rotated(theta), up.camera)
    r = generate_sample(0, i, RC, split="val")
    both = render(up.scene.rotated(theta), up.camera)
    assert both.mask.sum() > r["mask"].sum()  # the arm covers more pixels than the hand
    assert (r["mask"] & ~hand_only.mask).sum() == 0  # every mask pixel is on the hand
    fam = generate_val_family(0, i, RC)
    for k in (1, 2, 3):
        t = rotate_record(fam["val"][0], k)
        # exact by construction: integer pixel values moved or rounded, no float arithmetic compared
        assert np.array_equal(t["image"], fam[f"val_rot{90 * k}"][0]["image"])
        # exact by construction: integer pixel values moved or rounded, no float arithmetic compared
        assert np.array_equal(t["mask"], fam[f"val_rot{90 * k}"][0]["mask"])


def test_forearm_is_closed_and_outward():
    v, f = forearm_mesh()
    edges = {}
    for a, b, c in f:
        for e in ((a, b), (b, c), (c, a)):
            edges[e] = edges.get(e, 0) + 1
    assert max(edges.values()) == 1 and all((b, a) in edges for a, b in edges)
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    assert np.einsum("ij,ij->i", p0, np.cross(p1, p2)).sum() > 0


def test_clutter_background_turns_exactly_and_sensor_changes_pixels():
    bg = sample_background(np.random.default_rng(4), ("clutter",))
    a = bg.render(33)
    for k in (1, 2, 3):
        # exact by construction: at quarter turns rz_deg is a signed permutation, so pixel centres map onto pixel centres
        assert np.array_equal(bg.rotated(90 * k).render(33), np.rot90(a, k, axes=(0, 1)))
    # exact by construction: rot90 and flips move pixels, no arithmetic
    assert np.array_equal(bg.mirrored().render(33), a[:, ::-1])
    img = np.random.default_rng(0).uniform(size=(32, 32, 3))
    d = draw_world("realcrops", 0, 0, 1)
    # exact by construction: integer pixel values moved or rounded, no float arithmetic compared
    assert np.array_equal(apply_sensor(img, None), np.round(img * 255).astype(np.uint8))
    assert not np.array_equal(apply_sensor(img, d), apply_sensor(img, None))
    assert isinstance(bg, Background) and bg.kind == "clutter"
