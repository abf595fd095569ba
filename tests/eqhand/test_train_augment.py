"""Training with the ``real`` schedule's hooks: augmentation and warm-up + cosine, resumed exactly."""

import pytest
import torch

from eqhand.presets import TrainConfig
from eqhand.train import train
from training_standins import BarData, blueprint

AUG = {"brightness": 0.3, "contrast": 0.2, "colour": 0.1, "noise": 0.02, "scale": 0.1, "translate": 0.1}


def cfg(**kw):
    base = dict(model="standin_sym", model_overrides={"width": 4}, epochs=3, batch_size=4, lr=1e-2, image_size=16,
                val_split=None, lr_schedule="cosine", warmup_epochs=1, augment=AUG, preset="test")
    base.update(kw)
    return TrainConfig(**base)


def run(c, out, **kw):
    return train(c, out_dir=out, train_set=BarData(8), blueprint=blueprint(), progress=False, **kw)


def test_warmup_cosine_rates_and_augmentation_change_the_losses(tmp_path):
    res = run(cfg(), tmp_path / "aug")
    assert [r["lr"] for r in res.history] == pytest.approx([1e-2, 1e-2, 5e-3])  # warm-up of 1 epoch, then cosine
    plain = run(cfg(augment={}), tmp_path / "plain")
    assert plain.history[0]["loss"] != res.history[0]["loss"]  # the jitter reached the model's inputs


def test_resume_with_augmentation_is_exact(tmp_path):
    full = run(cfg(), tmp_path / "full")
    run(cfg(), tmp_path / "part", stop_after_epochs=1)
    resumed = run(cfg(), tmp_path / "part", resume=True)
    assert [r["loss"] for r in resumed.history] == [r["loss"] for r in full.history]  # CPU, deterministic
    for k, v in full.model.state_dict().items():
        assert torch.equal(v, resumed.model.state_dict()[k]), k


def test_bad_augment_settings_are_refused_before_training(tmp_path):
    from eqhand.errors import UsageError

    with pytest.raises(UsageError, match="unknown augment settings"):
        run(cfg(augment={"rotation": 10}), tmp_path / "bad")
    assert not (tmp_path / "bad").exists()
