"""Fine-tuning on data with joints and no meshes (issue 11): a synthetic-trained checkpoint is
fine-tuned on a joints-only fixture in Ge et al.'s public layout (the proportional 500/83 split),
through the joint loss and the template Laplacian; resume continues it exactly."""

import sys
from pathlib import Path

import pytest
import torch

from eqhand.data.dataset import make_synthetic
from eqhand.hand.joints import JointRegressor
from eqhand.presets import TrainConfig
from eqhand.train import read_log, train
from eqhand.checkpoint import load_checkpoint
from training_standins import model_fn, standin_models_on_template

sys.path.insert(0, str(Path(__file__).parent / "data"))
from ge2019_fixture import write_ge2019_fixture  # noqa: E402

SIZE = 16


def cfg(**kw):
    base = dict(model="standin_plain", model_overrides={"width": 4}, epochs=2, batch_size=4, lr=1e-3,
                lr_step_epochs=10, lr_gamma=0.5, image_size=SIZE, val_split="val", seed=0, preset="test")
    base.update(kw)
    return TrainConfig(**base)


@pytest.fixture(scope="module")
def joints_only(tmp_path_factory):
    root = tmp_path_factory.mktemp("ge_joints_only")
    write_ge2019_fixture(root, n=8, meshes=False, left=True)  # 7 train + 1 val, all left hands
    return root


@pytest.fixture(scope="module")
def synthetic_checkpoint(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth_run")
    train(cfg(epochs=1, val_split=None), out_dir=out, train_set=make_synthetic(4, size=SIZE, seed=0),
          blueprint=standin_models_on_template(), progress=False)
    return out / "latest.pt"


def test_fine_tune_on_joints_only_data_with_resume(joints_only, synthetic_checkpoint, tmp_path):
    full = train(cfg(), out_dir=tmp_path / "full", data=joints_only, train_split="train",
                 init_checkpoint=synthetic_checkpoint, blueprint=standin_models_on_template(), progress=False)
    h = full.history
    assert [r["samples"] for r in h] == [7, 7]  # the training split of the 8-sample fixture
    assert h[-1]["val"]["count"] == 1 and "mpvpe" not in h[-1]["val"] and h[-1]["val"]["mpjpe"] > 0
    assert full.best["metric"] == "val_mpjpe"
    assert all(r["vertex"] == 0.0 and r["loss"] > 0 for r in h)  # no mesh term: joints only
    ck = load_checkpoint(full.latest_path)
    reg = JointRegressor.from_dict(ck["extra"]["joint_regressor"])
    assert reg.topology_hash == ck["topology_hash"]
    assert ck["extra"]["init_checkpoint"] == str(synthetic_checkpoint)
    # the fine-tune started from the synthetic weights, not from scratch
    init = load_checkpoint(synthetic_checkpoint)["model"]
    scratch = train(cfg(epochs=1), out_dir=tmp_path / "scratch", data=joints_only, blueprint=standin_models_on_template(),
                    progress=False)
    assert read_log(tmp_path / "scratch")[0]["loss"] != h[0]["loss"]
    assert not torch.equal(scratch.model.state_dict()["mean"], init["mean"])
    # interrupted after one epoch, resumed: the same losses and weights as the uninterrupted run
    part = tmp_path / "part"
    train(cfg(), out_dir=part, data=joints_only, init_checkpoint=synthetic_checkpoint, blueprint=standin_models_on_template(),
          progress=False, stop_after_epochs=1)
    resumed = train(cfg(), out_dir=part, data=joints_only, init_checkpoint=synthetic_checkpoint,
                    blueprint=standin_models_on_template(), progress=False, resume=True)
    assert [r["loss"] for r in resumed.history] == [r["loss"] for r in h]
    for k, v in full.model.state_dict().items():
        # bit-identical on one machine: resuming replays the same operations (across CPU vendors only close: docs/TRAINING.md)
        assert torch.equal(v, resumed.model.state_dict()[k]), k


def test_eval_on_the_joints_only_set_fixed_and_rotated(joints_only, synthetic_checkpoint):
    from eqhand.checkpoint import load_checkpoint as load
    from eqhand.evaluate import evaluate_splits, format_results, summarise

    model = model_fn({"name": "standin_plain", "overrides": {"width": 4}})
    model.load_state_dict(load(synthetic_checkpoint)["model"])
    res = evaluate_splits(model, joints_only, image_size=SIZE)
    assert set(res) == {"val", "val_rot90", "val_rot180", "val_rot270", "val_rot45"}
    for r in res.values():
        assert "mpvpe" not in r and r["mpjpe"] > 0 and 0 <= r["auc_20_50"] <= 1
    assert res["val_rot45"]["count"] == 8 * res["val"]["count"]
    assert set(res["val_rot45"]["per_angle"]) == {str(45 * k) for k in range(8)}
    s = summarise(res, "mpjpe")
    assert s["fixed"] == res["val"]["mpjpe"] and s["rotated"] is not None
    text = format_results(res)
    assert "mpjpe: fixed" in text and "45-degree set" in text
