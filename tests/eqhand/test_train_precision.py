"""Training precision (``TrainConfig.precision``) and the trainer's time per part.

Identities kept: a bf16 run computes its forward pass in bfloat16 (seen by a hook) and everything
it stores in float32 (parameters, Adam's moments, the losses); its checkpoint records the precision
used, and a resumed run keeps it whatever it is asked; ``auto`` follows the CPU's bf16 flags. The
fp32 run is the negative control (its forward pass is float32). Tiny stand-in model, CPU, seconds.
"""

import pytest
import torch

import eqhand.checkpoint as ckpt_io
import eqhand.precision
from eqhand.presets import TrainConfig
from eqhand.train import TIME_KEYS, train
from training_standins import BarData, blueprint


def cfg(**kw):
    base = dict(model="standin_plain", model_overrides={"width": 4}, epochs=2, batch_size=4, lr=3e-3,
                image_size=16, val_split=None, preset="test", seed=0)
    base.update(kw)
    return TrainConfig(**base)


def run(out, config, **kw):
    """Train; returns the result and the dtypes the model's head produced during training."""
    seen = []
    bp = blueprint()
    build = bp.build

    def build_and_watch(mcfg):
        model = build(mcfg)
        model.head.register_forward_hook(lambda m, i, o: seen.append(o.dtype) if m.training else None)
        return model

    bp = type(bp)(build=build_and_watch, mesh=bp.mesh)
    res = train(config, out_dir=out, train_set=BarData(8), blueprint=bp, progress=False, **kw)
    return res, set(seen)


def stored_dtypes(path):
    ck = ckpt_io.load_checkpoint(path)
    moments = [v for s in ck["optimizer"]["state"].values() for k, v in s.items() if k in ("exp_avg", "exp_avg_sq")]
    return {t.dtype for t in ck["model"].values() if t.is_floating_point()} | {t.dtype for t in moments}, ck


def test_bf16_runs_the_forward_pass_in_bf16_and_stores_float32(tmp_path):
    res, seen = run(tmp_path, cfg(precision="bf16"))
    assert seen == {torch.bfloat16} and res.precision == "bf16"
    dtypes, ck = stored_dtypes(tmp_path / ckpt_io.LATEST)
    assert dtypes == {torch.float32}
    assert ck["extra"]["precision"] == {"asked": "bf16", "used": "bf16", "reason": "asked for"}
    assert ck["train_config"]["precision"] == "bf16"
    assert all(torch.isfinite(torch.tensor(r["loss"])) for r in res.history)
    assert res.history[-1]["loss"] < res.history[0]["loss"]


def test_fp32_is_the_negative_control(tmp_path):
    res, seen = run(tmp_path, cfg())
    assert seen == {torch.float32} and res.precision == "fp32"


def test_resume_keeps_the_precision_the_run_was_trained_in(tmp_path, capsys):
    run(tmp_path, cfg(precision="bf16"), stop_after_epochs=1)
    res, seen = run(tmp_path, cfg(precision="fp32"), resume=True)
    assert seen == {torch.bfloat16} and res.precision == "bf16"
    assert "resuming in bf16" in capsys.readouterr().err
    assert ckpt_io.load_checkpoint(tmp_path / ckpt_io.LATEST)["extra"]["precision"]["used"] == "bf16"


@pytest.mark.parametrize("native", [False, True])
def test_auto_follows_the_cpu(tmp_path, monkeypatch, native):
    monkeypatch.setattr(eqhand.precision, "cpu_bf16", lambda cpuinfo=None: (native, "stand-in flags"))
    res, seen = run(tmp_path, cfg(precision="auto", epochs=1))
    want = "bf16" if native else "fp32"
    assert res.precision == want and seen == {torch.bfloat16 if native else torch.float32}
    rec = ckpt_io.load_checkpoint(tmp_path / ckpt_io.LATEST)["extra"]["precision"]
    assert rec == {"asked": "auto", "used": want, "reason": "stand-in flags"}


def test_an_unknown_precision_is_refused(tmp_path):
    with pytest.raises(ValueError, match="expected one of auto, bf16, fp32, found 'half'"):
        run(tmp_path, cfg(precision="half"))


def test_the_trainer_reports_its_time_per_part(tmp_path):
    res, _ = run(tmp_path, cfg(epochs=3, val_every=1), val_set=BarData(4, seed=1))
    parts = res.timing
    assert {"set_up", "data", "step", "validate", "save", "plot"} <= set(parts)
    assert parts["step"]["count"] == 6 and parts["validate"]["count"] == 3 and parts["save"]["count"] == 3
    for r in res.history:
        assert set(TIME_KEYS) <= set(r) and r["step_s"] + r["data_s"] <= r["time_s"] + 1e-3
    assert sum(r["step_s"] for r in res.history) == pytest.approx(parts["step"]["wall_s"], abs=0.01)
