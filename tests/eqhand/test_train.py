"""The training smoke test: the loss falls, checkpoints round-trip, resume is identical, and the
trained model is still equivariant. Plus the presets."""

import json

import pytest
import torch
from eqcheck.actions import ImageToMesh
from eqcheck.check import check_equivariance
from eqcheck.groups import C

from eqhand.evaluate import Rotated90, evaluate_model, rz_camera
from eqhand.presets import AUTHORS_CODE, TrainConfig, get_preset
from eqhand.train import PLOT_NAME, model_from_checkpoint, read_log, train
from training_standins import TOPOLOGY_HASH, BarData, model_fn, neighbours

#: The smoke test's claim: the last epoch's mean training loss is at most this fraction of the first's.
LOSS_FRACTION = 0.5


def tiny_config(**kw):
    base = dict(model="standin_sym", model_preset="small", model_overrides={"width": 4, "dropout": 0.1},
                epochs=4, batch_size=4, lr=3e-2, lr_step_epochs=2, lr_gamma=0.5, image_size=16,
                val_split=None, seed=0, preset="test")
    base.update(kw)
    return TrainConfig(**base)


def run(cfg, out, **kw):
    return train(cfg, out_dir=out, train_set=BarData(16), val_set=BarData(8, seed=1), model_fn=model_fn,
                 neighbours=neighbours(), topology_hash=TOPOLOGY_HASH, progress=False, **kw)


def strip(history):
    return [{k: v for k, v in r.items() if k != "time_s"} for r in history]


def equivariance_error(model, x):
    """max over k of |f(rot90(x, k)) - f(x) Rz(-90k)^T| / max |f(x)| (camera-frame law, CONVENTIONS.md)."""
    model.eval()
    with torch.no_grad():
        y = model(x)
        errs = [(model(torch.rot90(x, k, dims=(-2, -1))) - y @ rz_camera(90.0 * k).T).abs().max() for k in (1, 2, 3)]
    return float(max(errs) / y.abs().max())


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    return run(tiny_config(), out)


def test_loss_falls_and_schedule_halves(uninterrupted):
    h = uninterrupted.history
    assert [r["epoch"] for r in h] == [1, 2, 3, 4]
    assert h[-1]["loss"] <= LOSS_FRACTION * h[0]["loss"], [r["loss"] for r in h]
    assert [r["lr"] for r in h] == pytest.approx([3e-2, 3e-2, 1.5e-2, 1.5e-2])
    assert all(r["steps"] == 4 and r["samples"] == 16 for r in h)
    assert h[0]["loss"] == pytest.approx(h[0]["vertex"] + 10 * h[0]["laplacian"])


def test_log_plot_and_checkpoints_written(uninterrupted):
    out = uninterrupted.out_dir
    assert strip(read_log(out)) == strip(uninterrupted.history)
    assert json.loads((out / "log.jsonl").read_text().splitlines()[0])["epoch"] == 1
    assert (out / PLOT_NAME).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert uninterrupted.latest_path.is_file() and uninterrupted.best_path.is_file()
    assert uninterrupted.best["metric"] == "val_mpvpe"


def test_checkpoint_round_trips(uninterrupted):
    model, ck = model_from_checkpoint(uninterrupted.latest_path, model_fn=model_fn, topology_hash=TOPOLOGY_HASH)
    assert ck["epoch"] == 4 and ck["train_config"]["lr"] == 3e-2
    x = BarData(4, seed=5)
    imgs = torch.stack([x[i]["image"] for i in range(4)])
    trained = uninterrupted.model.eval()
    with torch.no_grad():
        torch.testing.assert_close(model(imgs), trained(imgs), rtol=0, atol=0)


def test_resume_continues_identically(uninterrupted, tmp_path):
    first = run(tiny_config(), tmp_path, stop_after_epochs=2)
    assert [r["epoch"] for r in first.history] == [1, 2]
    with pytest.raises(FileExistsError, match="--resume"):
        run(tiny_config(), tmp_path)
    resumed = run(tiny_config(), tmp_path, resume=True)
    assert strip(resumed.history) == strip(uninterrupted.history)  # same losses, bit for bit
    for (k, a), (_, b) in zip(resumed.model.state_dict().items(), uninterrupted.model.state_dict().items()):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=k)


def end_to_end_check(model, x):
    """eqcheck's end-to-end law (image CCW by theta, camera-frame mesh by Rz(-theta)) over C4: exact elements."""
    law = ImageToMesh(C(4))
    return check_equivariance(model, x, law.image, law.points, record=False, name="smoke test, end to end")


def test_trained_model_still_passes_the_end_to_end_check(uninterrupted):
    x = torch.stack([BarData(3, seed=7)[i]["image"] for i in range(3)])
    res = end_to_end_check(uninterrupted.model, x)
    assert res.status == "passed", res
    assert equivariance_error(uninterrupted.model, x) < 1e-5  # the same law, measured directly
    # its rotated validation error equals its fixed one
    val = BarData(8, seed=1)
    fixed = evaluate_model(uninterrupted.model, val)["mpvpe"]
    rotated = evaluate_model(uninterrupted.model, Rotated90(val, 1))["mpvpe"]
    assert rotated == pytest.approx(fixed, rel=1e-4)


def test_negative_control_plain_model_fails_the_check(tmp_path):
    res = run(tiny_config(model="standin_plain", epochs=2), tmp_path)
    x = torch.stack([BarData(3, seed=7)[i]["image"] for i in range(3)])
    assert end_to_end_check(res.model, x).status == "failed"
    assert equivariance_error(res.model, x) > 1e-2


def test_presets():
    paper = get_preset("paper", "emlp")
    assert (paper.lr, paper.lr_step_epochs, paper.lr_gamma, paper.epochs, paper.batch_size, paper.image_size) == (
        1e-5, 100, 0.5, 1000, 8, 256)
    assert (paper.lambda_v, paper.lambda_l, paper.laplacian_from_epoch) == (1.0, 10.0, 0)
    authors = get_preset("paper", "emlp", **AUTHORS_CODE)
    assert (authors.lr, authors.laplacian_from_epoch) == (1e-3, 50)
    cpu = get_preset("cpu", "mlp")
    assert cpu.image_size < 256 and cpu.epochs < 1000 and cpu.model == "mlp"
    with pytest.raises(ValueError, match="unknown training preset 'fast'"):
        get_preset("fast")
    with pytest.raises(ValueError, match="unknown training settings"):
        get_preset("cpu", "emlp", learning_rate=1)
    with pytest.raises(ValueError, match="batch_size must be > 0"):
        get_preset("cpu", "emlp", batch_size=0)


def test_laplacian_warmup(tmp_path):
    res = run(tiny_config(epochs=2, laplacian_from_epoch=1, model_overrides={"width": 4}), tmp_path)
    assert [r["laplacian_weight"] for r in res.history] == [0.0, 10.0]
    assert res.history[0]["loss"] == pytest.approx(res.history[0]["vertex"])
