"""best.pt and latest.pt stay consistent after a crash at any write, stale temporaries are cleaned,
and an old run whose best.pt lags behind latest.pt's record is repaired on resume (issue 14, 11).

Identity kept: after any crash and ``--resume``, ``epoch(best.pt) == latest.pt["best"]["epoch"]``
and the weights equal an uninterrupted run's. Tiny stand-in model, CPU, seconds.
"""

import shutil

import pytest
import torch

import eqhand.checkpoint as ckpt_io
from eqhand.presets import TrainConfig
from eqhand.train import train
from training_standins import BarData, blueprint

EPOCHS = 4


def cfg(**kw):
    base = dict(model="standin_plain", model_overrides={"width": 4}, epochs=EPOCHS, batch_size=4, lr=3e-3,
                image_size=16, val_split=None, preset="test", seed=0)
    base.update(kw)
    return TrainConfig(**base)


def run(out, **kw):
    return train(cfg(), out_dir=out, train_set=BarData(8), blueprint=blueprint(),
                 progress=False, **kw)


def consistent(out):
    latest = ckpt_io.load_checkpoint(out / ckpt_io.LATEST)
    best = ckpt_io.load_checkpoint(out / ckpt_io.BEST)
    return latest, best, best["epoch"] == latest["best"]["epoch"]


def same_weights(a, b):
    # bit-identical on one machine: resuming replays the same operations (across CPU vendors only close: docs/TRAINING.md)
    return all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"])


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("whole")
    run(out)
    latest, best, ok = consistent(out)
    assert ok and best["epoch"] == EPOCHS  # the training loss falls every epoch here: each epoch is the best
    return latest, best


@pytest.mark.parametrize("crash_at", ["best", "latest"])
def test_a_crash_at_either_write_resumes_to_a_consistent_identical_run(uninterrupted, tmp_path, monkeypatch, crash_at):
    real = ckpt_io.atomic_torch_save
    seen = {"n": 0}

    def crashing(obj, path):
        if obj["epoch"] == 3 and path.name == (ckpt_io.BEST if crash_at == "best" else ckpt_io.LATEST):
            fd, tmp = ckpt_io.temp_file(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            import os

            os.close(fd)  # the zero-byte temporary a kill -9 leaves behind
            raise KeyboardInterrupt("killed between the writes")
        seen["n"] += 1
        return real(obj, path)

    monkeypatch.setattr(ckpt_io, "atomic_torch_save", crashing)
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path)
    monkeypatch.setattr(ckpt_io, "atomic_torch_save", real)
    latest = ckpt_io.load_checkpoint(tmp_path / ckpt_io.LATEST)
    best = ckpt_io.load_checkpoint(tmp_path / ckpt_io.BEST)
    assert latest["epoch"] == 2
    assert best["epoch"] >= latest["best"]["epoch"]  # best.pt is never older than the best latest.pt records
    assert list(tmp_path.glob(".*.tmp"))
    (tmp_path / ".notes.txt.mine.tmp").write_text("a user's hidden file")
    res = run(tmp_path, resume=True)
    assert [p.name for p in tmp_path.glob(".*.tmp")] == [".notes.txt.mine.tmp"]  # ours cleaned on start, theirs kept
    latest, best, ok = consistent(tmp_path)
    assert ok and res.best["epoch"] == best["epoch"] == uninterrupted[1]["epoch"]
    assert same_weights(best, uninterrupted[1]) and same_weights(latest, uninterrupted[0])


def test_a_stale_best_of_an_older_run_is_repaired_on_resume(uninterrupted, tmp_path, capsys):
    out = tmp_path / "run"
    run(out, stop_after_epochs=2)
    shutil.copyfile(out / ckpt_io.BEST, tmp_path / "best_epoch2.pt")
    run(out, resume=True, stop_after_epochs=3)
    shutil.copyfile(tmp_path / "best_epoch2.pt", out / ckpt_io.BEST)  # the state issue 14 found (killed between)
    latest, best, ok = consistent(out)
    assert not ok and latest["best"]["epoch"] == 3 and best["epoch"] == 2  # the negative control: it is stale
    run(out, resume=True, stop_after_epochs=3)  # no epoch left to train: only the repair runs
    latest, best, ok = consistent(out)
    assert ok and best["epoch"] == 3 and same_weights(best, latest)
    assert "repaired" in capsys.readouterr().err


def test_overwrite_starts_without_the_old_best(tmp_path):
    out = tmp_path / "run"
    run(out, stop_after_epochs=2)
    with pytest.raises(FileExistsError, match="already holds a training run"):
        run(out)
    (out / ckpt_io.LATEST).unlink()  # a user deletes latest.pt and starts over
    run(out, overwrite=True, stop_after_epochs=1)
    latest, best, ok = consistent(out)
    assert ok and best["epoch"] == 1
