"""``eqhand predict --hand auto`` (the CLI's default): the classifier chooses the side per image; the side,
its confidence and its source are printed and written to the joints JSON, and a mirrored photo gets
the other side and the mirrored joints."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from eqhand.apps.predict import predict_files
from training_standins import BarData, one_step_checkpoint, standin_models_on_template


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return one_step_checkpoint(tmp_path_factory.mktemp("run"), "standin_plain", standin_models_on_template())


def test_auto_hand_is_printed_written_and_mirror_consistent(checkpoint, tmp_path):
    arr = (np.asarray(BarData(1, max_angle=40)[0]["image"].permute(1, 2, 0)) * 255).astype(np.uint8)
    arr[2:6, 3:5] = [250, 30, 30]
    Image.fromarray(arr).save(tmp_path / "a.png")
    Image.fromarray(np.ascontiguousarray(arr[:, ::-1])).save(tmp_path / "b.png")
    said = []
    recs = predict_files(checkpoint, [tmp_path / "a.png", tmp_path / "b.png"], tmp_path / "out",
                         blueprint=standin_models_on_template(), log=said.append, formats=["ply"], hand="auto")
    ja, jb = (json.loads(Path(r["joints"]).read_text()) for r in recs)
    for j in (ja, jb):
        assert j["hand_source"] == "classifier" and 0.5 <= j["hand_confidence"] <= 1.0
        assert any(f"{j['hand']} hand (confidence {j['hand_confidence']:.3f}" in line for line in said)
    assert {ja["hand"], jb["hand"]} == {"left", "right"}  # the mirrored photo is the other hand
    assert ja["hand_confidence"] == pytest.approx(jb["hand_confidence"], abs=1e-4)
    assert np.allclose(np.array(jb["joints3d"]), np.array(ja["joints3d"]) * [-1, 1, 1], atol=1e-3)


def test_a_given_hand_is_written_as_given(checkpoint, tmp_path):
    arr = np.full((16, 16, 3), 90, np.uint8)
    arr[4:8, 5:7] = 200  # not constant: a blank frame is refused (eqhand.pixels)
    Image.fromarray(arr).save(tmp_path / "g.png")
    rec = predict_files(checkpoint, [tmp_path / "g.png"], tmp_path / "out", blueprint=standin_models_on_template(),
                        log=lambda _: None, formats=["ply"], hand="left")[0]
    j = json.loads(Path(rec["joints"]).read_text())
    assert (j["hand"], j["hand_source"]) == ("left", "given") and "hand_confidence" not in j
