"""Left and right hands (eqhand.hand.handedness), the data side: a generated left hand is the
mirrored right hand of the same stream (mesh exactly, image to rounding), its flag agrees with
``chirality`` and ``to_right_hand`` maps it back. The model side (``predict_hand``'s mirror
identity) is tested with eqhand.inference (tests/eqhand/test_inference.py).
"""

import numpy as np
import pytest
import torch

from eqhand.data.synthetic import SynthConfig, generate_sample, hand_is_left, rotate_record
from eqhand.hand import articulate, sample_orientation, sample_pose, sample_shape, template
from eqhand.hand.handedness import (
    chirality, is_left_of, mirror_faces, mirror_points, to_right_hand,
)


def test_chirality_is_rotation_invariant_and_mirror_odd():
    rng = np.random.default_rng(3)
    tpl = template()
    for _ in range(60):
        _, j = articulate(sample_pose(rng), sample_shape(rng), tpl)
        j = j @ sample_orientation(rng).T + rng.normal(size=3) * 200
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        q = q * np.sign(np.linalg.det(q))  # a proper rotation
        assert chirality(j) == 1 and chirality(j @ q.T) == 1
        assert chirality(mirror_points(j)) == -1
    with pytest.raises(ValueError, match="21, 3"):
        chirality(np.zeros((20, 3)))


def test_mirror_faces_reverses_winding_and_keeps_volume_positive():
    tpl = template()
    v = tpl.rest_vertices()
    def volume(v, f):
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        return np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6
    assert volume(v, tpl.faces) > 0
    assert volume(mirror_points(v), tpl.faces) < 0  # a mirror alone turns the mesh inside out
    assert volume(mirror_points(v), mirror_faces(tpl.faces)) == pytest.approx(volume(v, tpl.faces))


CFG = SynthConfig(size=32, left_fraction=0.5)


def test_generator_makes_both_hands_with_a_flag():
    flags = [hand_is_left(0, "train", i, 0.5) for i in range(40)]
    assert 8 < sum(flags) < 32
    assert not any(hand_is_left(0, "train", i, 0.0) for i in range(40))
    for i in range(6):
        r = generate_sample(0, i, CFG)
        assert r["is_left"] == flags[i]
        assert chirality(r["joints3d"]) == (-1 if flags[i] else 1)
        assert is_left_of(r) == flags[i]
        assert is_left_of({"joints3d": r["joints3d"]}) == flags[i]  # no flag: told by the joints


def test_left_hand_is_the_mirrored_right_hand_of_the_same_stream():
    i = next(i for i in range(40) if hand_is_left(0, "train", i, 0.5))
    left = generate_sample(0, i, CFG)
    right = generate_sample(0, i, SynthConfig(size=32, left_fraction=0.0))
    assert left["is_left"] and not right["is_left"]
    assert left["rotation_deg"] == right["rotation_deg"]  # the rest of the stream is unchanged
    # the upright scenes: the left one is the right one mirrored, its image the flipped image
    from eqhand.data.synthetic import _state, mirror_upright
    from eqhand.render import render
    up, _ = _state(0, "train", i, SynthConfig(size=32))
    m = mirror_upright(up)
    assert np.array_equal(m.scene.vertices, mirror_points(up.scene.vertices))
    a = render(m.scene, CFG.camera())
    b = render(up.scene, CFG.camera())
    assert (a.mask != b.mask[:, ::-1]).sum() <= 2
    assert np.abs(a.image[a.mask & b.mask[:, ::-1]] - b.image[:, ::-1][a.mask & b.mask[:, ::-1]]).max() < 1e-9


def test_left_records_still_turn_exactly_and_map_back_to_right_hands():
    from eqhand.data.dataset import record_to_sample
    i = next(i for i in range(40) if hand_is_left(0, "val", i, 0.5))
    r = generate_sample(0, i, CFG, split="val")
    t = rotate_record(r, 1)
    assert t["is_left"] and chirality(t["joints3d"]) == -1
    s = record_to_sample(r)
    s["is_left"] = True
    rh = to_right_hand(s)
    assert rh["mirrored"] and chirality(rh["joints3d"].numpy()) == 1
    assert torch.equal(rh["image"], torch.flip(s["image"], dims=(-1,)))
    assert torch.equal(rh["vertices"][:, 0], -s["vertices"][:, 0])
    uv = rh["joints2d"].numpy()
    assert np.allclose(uv[:, 0], 31 - s["joints2d"][:, 0].numpy())
