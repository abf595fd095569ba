import numpy as np
import pytest

from eqhand.data.synthetic import (
    SynthConfig, _state, generate_records, generate_sample, generate_val_family, rotate_record,
)
from eqhand.hand import template
from eqhand.render import PinholeCamera, render, rotate_image

CFG = SynthConfig(size=32)


def test_record_keys_shapes_and_units():
    r = generate_sample(0, 3, CFG)
    assert r["image"].shape == (32, 32, 3) and r["image"].dtype == np.uint8
    assert r["mask"].shape == (32, 32) and r["mask"].dtype == bool and 0.05 < r["mask"].mean() < 0.9
    for key, shape in (("vertices", (954, 3)), ("vertices_cam", (954, 3)), ("joints3d", (21, 3)),
                       ("joints2d", (21, 2)), ("K", (3, 3)), ("root", (3,))):
        assert r[key].shape == shape and r[key].dtype == np.float32, key
    assert np.allclose(r["vertices"], r["vertices_cam"] - r["root"], atol=1e-3)
    assert np.allclose(r["joints3d"][0], 0, atol=1e-4)  # root-relative: the wrist at the origin
    K = r["K"].astype(np.float64)
    assert K[0, 0] == K[1, 1] and K[0, 2] == K[1, 2] == 15.5
    j = r["joints3d"].astype(np.float64) + r["root"]
    assert np.allclose(K[0, 0] * j[:, 0] / j[:, 2] + 15.5, r["joints2d"][:, 0], atol=1e-3)
    extent = np.ptp(r["vertices"], axis=0)
    assert 60 < extent.max() < 230  # millimetres
    assert -30 <= r["rotation_deg"] <= 30 and r["extra_rotation_deg"] == 0.0 and r["index"] == 3


def test_same_seed_same_arrays_other_seed_other_hand():
    a, b = generate_sample(1, 2, CFG), generate_sample(1, 2, CFG)
    for k in a:
        # exact by construction: the same operations on the same values in one process
        assert np.array_equal(a[k], b[k]), k
    c = generate_sample(2, 2, CFG)
    assert not np.array_equal(a["vertices"], c["vertices"])
    d = generate_sample(1, 2, CFG, split="val")
    assert not np.array_equal(a["vertices"], d["vertices"])  # train and val hands are independent
    assert len(generate_records(2, 0, CFG)) == 2


def test_rotation_range_is_respected():
    cfg = SynthConfig(size=16, rotation_range_deg=10.0)
    rots = [_state(0, "train", i, cfg)[1] for i in range(30)]
    assert max(abs(r) for r in rots) <= 10.0 and np.std(rots) > 2.0
    assert _state(0, "train", 0, SynthConfig(size=16, rotation_range_deg=0.0))[1] == 0.0
    with pytest.raises(ValueError, match="rotation_range_deg"):
        SynthConfig(rotation_range_deg=200.0)


def test_rotated_records_equal_a_rerender_exactly():
    # rotate_record (np.rot90 of the pixels) == rendering the scene turned by 90 degrees
    cfg = SynthConfig(size=33)
    up, theta = _state(0, "val", 1, cfg)
    scene = up.scene.rotated(theta)
    base = generate_sample(0, 1, cfg, split="val")
    img = render(scene.rotated(90), cfg.camera()).image
    # exact by construction: integer pixel values moved or rounded, no float arithmetic compared
    assert np.array_equal(rotate_record(base, 1)["image"], np.round(img * 255).astype(np.uint8))
    fam = generate_val_family(0, 1, cfg)
    # exact by construction: integer pixel values moved or rounded, no float arithmetic compared
    assert np.array_equal(fam["val"][0]["image"], base["image"])
    for k, split in ((1, "val_rot90"), (2, "val_rot180"), (3, "val_rot270")):
        r = fam[split][0]
        # exact by construction: integer pixel values moved or rounded, no float arithmetic compared
        assert np.array_equal(r["image"], np.rot90(base["image"], k))
        assert r["extra_rotation_deg"] == 90 * k and np.isclose(r["rotation_deg"], base["rotation_deg"] + 90 * k)
        x, y = base["vertices"][:, 0], base["vertices"][:, 1]
        expect = {1: (y, -x), 2: (-x, -y), 3: (-y, x)}[k]  # points @ Rz(-90 k).T, exactly
        # exact by construction: sign flips and coordinate swaps, no rounding
        assert np.array_equal(r["vertices"][:, 0], expect[0]) and np.array_equal(r["vertices"][:, 1], expect[1])
    r45 = fam["val_rot45"]
    assert [r["extra_rotation_deg"] for r in r45] == [45.0 * k for k in range(8)]
    # exact by construction: integer pixel values moved or rounded, no float arithmetic compared
    assert np.array_equal(r45[2]["image"], fam["val_rot90"][0]["image"])
    # exact by construction: integer pixel values moved or rounded, no float arithmetic compared
    assert np.array_equal(r45[3]["image"], np.rot90(r45[1]["image"], 1))


def test_45_degree_records_are_rerendered_not_interpolated():
    cfg = SynthConfig(size=48)
    fam = generate_val_family(0, 0, cfg)
    base, r45 = fam["val"][0], fam["val_rot45"][1]
    interp = rotate_image(base["image"].astype(float), 45, channels_last=True)
    c = 23.5
    yy, xx = np.mgrid[:48, :48]
    disc = (yy - c) ** 2 + (xx - c) ** 2 < 20 ** 2
    d = np.abs(r45["image"].astype(float) - interp).max(axis=-1)[disc]
    assert 0 < d.mean() < 12  # close (in 8-bit levels) but not identical
    assert np.allclose(r45["vertices"], base["vertices"] @ np.array(
        [[np.cos(np.pi / 4), np.sin(np.pi / 4), 0], [-np.sin(np.pi / 4), np.cos(np.pi / 4), 0], [0, 0, 1]]).T, atol=1e-3)
    assert PinholeCamera(48, 1.0).centre == c and template().n_vertices == 954
