"""The training smoke test, on the real small EMLP and synthetic hands: the loss falls by a stated
fraction, checkpoints round-trip, resume continues identically, and the trained model still passes
eqcheck's end-to-end equivariance check (the MLP baseline, trained the same way, fails it).
Plus the presets and the Laplacian warm-up (with a tiny stand-in model)."""

import json

import pytest
import torch
from eqcheck.actions import ImageToMesh
from eqcheck.check import check_equivariance
from eqcheck.groups import C

from eqhand.data.dataset import make_synthetic
from eqhand.evaluate import Rotated90, evaluate_model, rz_camera
from eqhand.presets import AUTHORS_CODE, TrainConfig, get_preset
from eqhand.inference import model_from_checkpoint
from eqhand.train import PLOT_NAME, TIME_KEYS, read_log, train
from training_standins import BarData, blueprint

#: The smoke test's claim: the last epoch's mean training loss is at most this fraction of the first's.
#: Measured with smoke_config() over seeds 0-19 (AMD EPYC, one thread each): 0.279-0.936, median
#: 0.547 (seed 0: 0.765 with one thread, 0.769 with two; it was under 0.75 on an Intel Xeon: the
#: trajectory differs in the last digits between CPUs, docs/TRAINING.md). The bound sits 0.034
#: above the worst seed (18, whose loss spiked at epoch 5) and 0.2 above seed 0, which this test runs.
LOSS_FRACTION = 0.97
SIZE = 32  # the EMLP takes any size divisible by 32; small keeps the test fast


@pytest.fixture(scope="module")
def hands():
    return make_synthetic(16, size=SIZE, seed=0), make_synthetic(4, size=SIZE, seed=1, split="val")


def smoke_config(**kw):
    base = dict(model="emlp", model_preset="small", epochs=8, batch_size=4, lr=3e-2, lr_step_epochs=6,
                lr_gamma=0.5, image_size=SIZE, val_split=None, seed=0, preset="test")
    base.update(kw)
    return TrainConfig(**base)


def run(cfg, out, hands, **kw):
    train_set, val_set = hands
    return train(cfg, out_dir=out, train_set=train_set, val_set=val_set, progress=False, **kw)


def strip(history):
    return [{k: v for k, v in r.items() if k not in TIME_KEYS} for r in history]


def end_to_end_check(model, x):
    """eqcheck's end-to-end law (image CCW by theta, camera-frame mesh by Rz(-theta)) over C4: exact elements."""
    law = ImageToMesh(C(4))
    return check_equivariance(model, x, law.image, law.points, record=False, name="smoke test, end to end")


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory, hands):
    return run(smoke_config(), tmp_path_factory.mktemp("full"), hands)


def test_loss_falls_and_schedule_halves(uninterrupted):
    h = uninterrupted.history
    assert [r["epoch"] for r in h] == list(range(1, 9))
    assert h[-1]["loss"] <= LOSS_FRACTION * h[0]["loss"], [r["loss"] for r in h]
    assert [r["lr"] for r in h] == pytest.approx([3e-2] * 6 + [1.5e-2] * 2)
    assert all(r["steps"] == 4 and r["samples"] == 16 for r in h)
    assert h[0]["loss"] == pytest.approx(h[0]["vertex"] + 10 * h[0]["laplacian"])


def test_log_plot_and_checkpoints_written(uninterrupted):
    out = uninterrupted.out_dir
    assert strip(read_log(out)) == strip(uninterrupted.history)
    assert json.loads((out / "log.jsonl").read_text().splitlines()[0])["epoch"] == 1
    assert (out / PLOT_NAME).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert uninterrupted.latest_path.is_file() and uninterrupted.best_path.is_file()
    assert uninterrupted.best["metric"] == "val_mpvpe"


def test_checkpoint_round_trips(uninterrupted, hands):
    model, ck = model_from_checkpoint(uninterrupted.latest_path, device="cpu")
    assert ck["epoch"] == 8 and ck["train_config"]["lr"] == 3e-2
    assert ck["model_config"] == {"name": "emlp", "preset": "small", "overrides": {"image_size": SIZE}}
    imgs = torch.stack([hands[1][i]["image"] for i in range(4)])
    trained = uninterrupted.model.eval()
    with torch.no_grad():
        torch.testing.assert_close(model(imgs), trained(imgs), rtol=0, atol=0)


def test_resume_continues_identically(uninterrupted, hands, tmp_path):
    first = run(smoke_config(), tmp_path, hands, stop_after_epochs=5)  # interrupted across the lr step
    assert [r["epoch"] for r in first.history] == [1, 2, 3, 4, 5]
    with pytest.raises(FileExistsError, match="--resume"):
        run(smoke_config(), tmp_path, hands)
    # as if killed after logging epoch 6 but before its checkpoint: resume drops that line
    with open(tmp_path / "log.jsonl", "a") as fh:
        fh.write(json.dumps({**first.history[-1], "epoch": 6, "loss": -1.0}) + "\n")
    resumed = run(smoke_config(), tmp_path, hands, resume=True)
    assert strip(resumed.history) == strip(uninterrupted.history)  # same losses, bit for bit
    for (k, a), (_, b) in zip(resumed.model.state_dict().items(), uninterrupted.model.state_dict().items()):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=k)


def test_trained_model_still_passes_the_end_to_end_check(uninterrupted, hands):
    val = hands[1]
    x = torch.stack([val[i]["image"] for i in range(4)])
    res = end_to_end_check(uninterrupted.model, x)
    assert res.status == "passed", res
    # its rotated validation error equals its fixed one
    fixed = evaluate_model(uninterrupted.model, val)["mpvpe"]
    rotated = evaluate_model(uninterrupted.model, Rotated90(val, 1))["mpvpe"]
    assert rotated == pytest.approx(fixed, rel=1e-4)


def test_negative_control_mlp_trained_the_same_way_fails_the_check(hands, tmp_path):
    res = run(smoke_config(model="mlp", epochs=2, lr=1e-3), tmp_path, hands)
    x = torch.stack([hands[1][i]["image"] for i in range(4)])
    assert end_to_end_check(res.model, x).status == "failed"
    law = rz_camera(90.0)
    with torch.no_grad():
        m = res.model.eval()
        assert (m(torch.rot90(x, 1, dims=(-2, -1))) - m(x) @ law.T).abs().max() > 1.0


def test_presets():
    paper = get_preset("paper", "emlp")
    assert (paper.lr, paper.lr_step_epochs, paper.lr_gamma, paper.epochs, paper.batch_size, paper.image_size) == (
        1e-5, 100, 0.5, 1000, 8, 256)
    assert (paper.lambda_v, paper.lambda_l, paper.laplacian_from_epoch, paper.model_preset) == (1.0, 10.0, 0, "paper")
    authors = get_preset("paper", "emlp", **AUTHORS_CODE)
    assert (authors.lr, authors.laplacian_from_epoch) == (1e-3, 50)
    cpu = get_preset("cpu", "mlp")
    assert cpu.image_size < 256 and cpu.epochs < 1000 and cpu.model == "mlp" and cpu.model_preset == "small"
    with pytest.raises(ValueError, match="unknown training preset 'fast'"):
        get_preset("fast")
    with pytest.raises(ValueError, match="unknown training settings"):
        get_preset("cpu", "emlp", learning_rate=1)
    with pytest.raises(ValueError, match="batch_size must be > 0"):
        get_preset("cpu", "emlp", batch_size=0)
    # the paper's max pools in the paper preset; the cpu schedule's EMLP averages (issue 9), and a
    # user's model_overrides merge into the schedule's instead of dropping them
    assert paper.model_overrides == {} and get_preset("cpu", "mlp").model_overrides == {}
    assert get_preset("cpu", "emlp").model_overrides == {"encoder_pooling": "average"}
    assert get_preset("cpu", "emlp", model_overrides={"vectors": 16}).model_overrides == {
        "encoder_pooling": "average", "vectors": 16}
    assert get_preset("cpu", "emlp", model_overrides={"encoder_pooling": "max"}).model_overrides == {
        "encoder_pooling": "max"}


def test_laplacian_warmup(tmp_path):
    cfg = TrainConfig(model="standin_sym", model_overrides={"width": 4}, epochs=2, batch_size=4, lr=1e-2,
                      image_size=16, val_split=None, laplacian_from_epoch=1, preset="test")
    res = train(cfg, out_dir=tmp_path, train_set=BarData(8), blueprint=blueprint(), progress=False)
    assert [r["laplacian_weight"] for r in res.history] == [0.0, 10.0]
    assert res.history[0]["loss"] == pytest.approx(res.history[0]["vertex"])
