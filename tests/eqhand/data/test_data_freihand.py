"""The FreiHAND-style joints-only layout (images + K + xyz JSON, metres), written by the test."""

import json

import numpy as np
import pytest
import torch
from PIL import Image

from eqhand.data.errors import DataFileError
from eqhand.data.freihand import FreiHandDataset, looks_like_freihand
from eqhand.data.synthetic import SynthConfig, generate_sample
from eqhand.evaluate import evaluate_model


def _write(root, n=3, repeat=2):
    cfg = SynthConfig(size=32, left_fraction=0.5)
    recs = [generate_sample(1, i, cfg) for i in range(n)]
    (root / "training" / "rgb").mkdir(parents=True)
    for r in range(repeat):
        for i, rec in enumerate(recs):
            Image.fromarray(rec["image"]).save(root / "training" / "rgb" / f"{r * n + i:08d}.png")
    K = [rec["K"].astype(float).tolist() for rec in recs]
    K[1][0][2] += 3.0  # one off-centre principal point: re-centring must handle it
    (root / "training_K.json").write_text(json.dumps(K))
    xyz = [((rec["joints3d"] + rec["root"]) / 1000.0).astype(float).tolist() for rec in recs]
    (root / "training_xyz.json").write_text(json.dumps(xyz))
    return recs


def test_loads_joints_in_mm_with_handedness(tmp_path):
    recs = _write(tmp_path)
    assert looks_like_freihand(tmp_path)
    ds = FreiHandDataset(tmp_path)
    assert len(ds) == 6
    for k in (0, 2, 3):
        s = ds[k]
        rec = recs[k % 3]
        assert s["has_mesh"] is False and torch.isnan(s["vertices"]).all()
        assert s["is_left"] == rec["is_left"]
        assert torch.allclose(s["joints3d"], torch.from_numpy(rec["joints3d"]), atol=1e-3)  # centred: R = I
        # exact by construction: the same uint8 -> float / 255 operation on the same bytes
        assert torch.equal(s["image"], torch.from_numpy(rec["image"].transpose(2, 0, 1).copy()).float() / 255)
    off = ds.record(1)
    assert off["K"][0, 2] == off["K"][1, 2] == 15.5  # re-centred
    assert np.allclose(np.linalg.norm(off["joints3d"], axis=1), np.linalg.norm(recs[1]["joints3d"], axis=1), atol=1e-3)
    r = evaluate_model(_Const(), ds, batch_size=4)
    assert "mpvpe" not in r and r["count"] == 6 and r["mpjpe"] > 0


class _Const(torch.nn.Module):
    def forward(self, x):
        return torch.zeros(x.shape[0], 954, 3) + torch.linspace(-50, 50, 954)[None, :, None]


def test_errors_name_the_file(tmp_path):
    _write(tmp_path)
    (tmp_path / "training_xyz.json").write_text("[[1, 2]]")
    with pytest.raises(DataFileError, match="training_xyz.json has shape"):
        FreiHandDataset(tmp_path)
    (tmp_path / "training_xyz.json").unlink()
    with pytest.raises(DataFileError, match="training_xyz.json is missing"):
        FreiHandDataset(tmp_path)
