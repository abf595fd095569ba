"""eqhand predict writes the 21 joints (JSON, drawn on the overlay) and says which hand: a left hand
is predicted as the mirrored right hand, so a mirrored image with the other flag gives the
mirrored mesh and joints exactly."""

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from eqhand.hand.skeleton import JOINT_NAMES
from eqhand.apps.predict import predict_files
from eqhand.errors import UsageError
from training_standins import BarData, one_step_checkpoint, standin_models_on_template


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return one_step_checkpoint(tmp_path_factory.mktemp("run"), "standin_plain", standin_models_on_template())


def _predict(ckpt, img, out, **kw):
    return predict_files(ckpt, [img], out, blueprint=standin_models_on_template(), log=lambda _: None,
                         formats=["ply"], **kw)[0]


def test_joints_json_overlay_and_the_mirror_identity(checkpoint, tmp_path):
    arr = (np.asarray(BarData(1, max_angle=40)[0]["image"].permute(1, 2, 0)) * 255).astype(np.uint8)
    arr[2:6, 3:5] = [250, 30, 30]  # not left-right symmetric
    Image.fromarray(arr).save(tmp_path / "a.png")
    Image.fromarray(np.ascontiguousarray(arr[:, ::-1])).save(tmp_path / "b.png")
    ra = _predict(checkpoint, tmp_path / "a.png", tmp_path / "ra")
    rb = _predict(checkpoint, tmp_path / "b.png", tmp_path / "rb", hand="left")
    ja, jb = (json.loads(Path(r["joints"]).read_text()) for r in (ra, rb))
    assert ja["hand"] == "right" and jb["hand"] == "left" and ja["joint_names"] == list(JOINT_NAMES)
    a, b = np.array(ja["joints3d"]), np.array(jb["joints3d"])
    assert a.shape == (21, 3) and np.abs(a).max() > 1
    assert np.array_equal(b, a * [-1, 1, 1])  # exact by construction: sign flips and coordinate swaps, no rounding
    va = trimesh.load(ra["meshes"][0], process=False).vertices
    vb = trimesh.load(rb["meshes"][0], process=False).vertices
    assert np.array_equal(vb, va * [-1, 1, 1])  # exact by construction: sign flips and coordinate swaps, no rounding
    # negative control: the mirrored image called a right hand is not the mirrored answer
    rc = _predict(checkpoint, tmp_path / "b.png", tmp_path / "rc")
    c = np.array(json.loads(Path(rc["joints"]).read_text())["joints3d"])
    assert np.abs(c - a * [-1, 1, 1]).max() > 1e-3
    uv = np.array(ja["overlay_uv_px"])
    assert uv.shape == (21, 2)
    with Image.open(ra["overlay"]) as ov:
        px = np.asarray(ov).reshape(-1, 3)
    # the skeleton's colours are drawn (the mesh overlay alone is skin-tinted grey over the image)
    drawn = [(255, 200, 0), (60, 220, 60), (0, 180, 255), (200, 90, 255)]
    assert sum(int((px == c).all(axis=1).sum()) for c in drawn) > 10
    with pytest.raises(UsageError, match="is not a hand; expected one of"):
        _predict(checkpoint, tmp_path / "a.png", tmp_path / "rd", hand="both")
