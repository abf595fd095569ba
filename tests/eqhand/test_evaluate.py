"""Fixed and rotated validation: the in-memory rotated sets, resizing, metrics per split, Table 2's summary."""

import math

import pytest
import torch

from eqhand.evaluate import (ROTATED_SPLITS, Rotated90, available_splits, collate, evaluate_splits, open_split,
                             resize_images, rz_camera, summarise, write_json)
from training_standins import BarData, SymmetrisedNet


def test_rz_camera_is_rz_of_minus_theta():
    for theta in (45.0, 90.0, 180.0, 270.0, 30.0):
        a = -math.radians(theta)
        expected = torch.tensor([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
        torch.testing.assert_close(rz_camera(theta), expected, atol=1e-7, rtol=0)
    # exact at multiples of 90 degrees
    assert rz_camera(90.0).tolist() == [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]


def test_rotated90_matches_rendering_the_rotated_hand():
    # BarData draws the bar at the hand's in-plane angle: rendering the hand turned by +90 degrees must
    # equal the rotated sample, image and mesh (the convention the renderer satisfies).
    base = BarData(3, size=16, max_angle=10.0)
    turned = BarData(3, size=16, max_angle=10.0)
    turned.angles = base.angles + 90.0
    rot = Rotated90(base, 1)
    for i in range(3):
        r, t = rot[i], turned[i]
        torch.testing.assert_close(r["image"], t["image"], atol=1e-5, rtol=0)
        torch.testing.assert_close(r["vertices"], t["vertices"], atol=1e-3, rtol=1e-5)
        assert r["rotation_deg"] == pytest.approx(float(base.angles[i]) + 90.0)
        assert r["mask"].shape == (16, 16)
    # negative control: the opposite sign of the mesh rotation does not match
    wrong = base[0]["vertices"] @ rz_camera(-90.0).T
    assert (wrong - turned[0]["vertices"]).abs().max() > 1.0


def test_resize_is_exact_area_average_and_commutes_with_rot90():
    x = torch.rand(2, 3, 64, 64, generator=torch.Generator().manual_seed(0))
    small = resize_images(x, 16)
    torch.testing.assert_close(small[0, 0, 0, 0], x[0, 0, :4, :4].mean())
    torch.testing.assert_close(resize_images(torch.rot90(x, 1, (-2, -1)), 16), torch.rot90(small, 1, (-2, -1)))
    assert resize_images(x, 64) is x
    assert resize_images(x, 48).shape == (2, 3, 48, 48)
    with pytest.raises(ValueError, match="square"):
        resize_images(torch.zeros(1, 3, 4, 5), 2)


def test_collate_reports_missing_keys():
    batch = collate([BarData(2)[0], BarData(2)[1]])
    assert batch["image"].shape == (2, 3, 16, 16) and batch["vertices"].shape == (2, 954, 3)
    with pytest.raises(KeyError, match="'vertices'"):
        collate([{"image": torch.zeros(3, 4, 4)}])


class UprightMesh(torch.nn.Module):
    """Always predicts the upright template: not equivariant."""

    def __init__(self, template):
        super().__init__()
        self.register_buffer("template", template)

    def forward(self, x):
        return self.template.expand(x.shape[0], -1, -1)


def test_equivariant_model_keeps_its_error_under_rotation_and_plain_one_does_not():
    torch.manual_seed(0)
    val = BarData(8, seed=1)
    sets = {"val": val, **{s: Rotated90(val, k) for k, s in enumerate(ROTATED_SPLITS, start=1)}}
    eq = evaluate_splits(SymmetrisedNet(4), sets)
    plain = evaluate_splits(UprightMesh(val.template), sets)
    assert set(eq) == {"val", *ROTATED_SPLITS}
    s_eq, s_plain = summarise(eq), summarise(plain)
    assert s_eq["ratio"] == pytest.approx(1.0, abs=1e-4)
    assert s_plain["ratio"] > 3  # predicting the upright hand: fine when upright, far off when rotated
    assert s_eq["rot45"] is None
    assert set(eq["val"]) >= {"mpvpe", "pa_mpvpe", "f@5mm", "f@15mm", "count"}


def test_summarise_weights_by_sample_count():
    res = {"val": {"mpvpe": 2.0, "count": 4}, "val_rot90": {"mpvpe": 10.0, "count": 1},
           "val_rot180": {"mpvpe": 20.0, "count": 3}, "val_rot45": {"mpvpe": 7.0, "count": 8}}
    s = summarise(res)
    assert s == {"fixed": 2.0, "rotated": (10 + 60) / 4, "rot45": 7.0, "ratio": (70 / 4) / 2}


def test_losses_and_per_angle_breakdown():
    val = BarData(4, seed=1)
    rot = {"val_rot45": Rotated90(val, 2)}
    out = evaluate_splits(SymmetrisedNet(4), rot, neighbours=[[(i - 1) % 954, (i + 1) % 954] for i in range(954)])
    r = out["val_rot45"]
    assert r["vertex"] > 0 and r["laplacian"] > 0
    assert sum(v["count"] for v in r["per_angle"].values()) == 4


def test_open_split_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="eqhand data synth"):
        open_split(tmp_path / "nope", "val")
    (tmp_path / "train").mkdir()
    with pytest.raises(FileNotFoundError, match=r"found \['train'\]"):
        open_split(tmp_path, "val")
    (tmp_path / "val").mkdir()
    assert available_splits(tmp_path) == ["val", *ROTATED_SPLITS]  # rotated 90s can be built from val


def test_write_json_atomic(tmp_path):
    p = write_json({"a": 1}, tmp_path / "x" / "r.json")
    assert p.read_text().strip().startswith("{") and list(p.parent.iterdir()) == [p]
