"""Checkpoints: round trip, weights_only loading, atomic writes, RNG states, refusal of a mismatch."""

import random

import numpy as np
import pytest
import torch

from eqhand import checkpoint as ck
from training_standins import PlainNet

CONFIG = {"name": "standin_plain", "preset": "small", "overrides": {"width": 4}}


def make_state(model, epoch=3):
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=2, gamma=0.5)
    model(torch.rand(2, 3, 8, 8)).sum().backward()
    opt.step()
    sched.step()
    return opt, sched


def test_round_trip_restores_everything(tmp_path):
    torch.manual_seed(0)
    model = PlainNet(width=4)
    opt, sched = make_state(model)
    path = ck.save_checkpoint(tmp_path / "latest.pt", model=model, model_config=CONFIG, topology_hash="abc",
                              epoch=3, global_step=17, optimizer=opt, scheduler=sched,
                              train_config={"lr": 1e-3, "epochs": 10}, metrics={"loss": 1.5},
                              best={"epoch": 2, "value": 1.2})
    expected_rand = torch.rand(3)  # what the RNG gives right after the save
    expected_np = np.random.rand(2)
    expected_py = random.random()

    torch.manual_seed(123)
    other = PlainNet(width=4)
    opt2, sched2 = make_state(other)
    loaded = ck.load_checkpoint(path)
    assert (loaded["epoch"], loaded["global_step"]) == (3, 17)
    assert loaded["train_config"] == {"lr": 1e-3, "epochs": 10}
    assert loaded["best"] == {"epoch": 2, "value": 1.2}
    epoch = ck.restore(loaded, other, opt2, sched2, model_config=CONFIG, topology_hash="abc")
    assert epoch == 3
    for (k, a), (_, b) in zip(model.state_dict().items(), other.state_dict().items()):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=k)
    assert sched2.state_dict() == sched.state_dict()
    s1, s2 = opt.state_dict(), opt2.state_dict()
    assert s1["param_groups"] == s2["param_groups"]
    for i in s1["state"]:
        torch.testing.assert_close(s1["state"][i]["exp_avg"], s2["state"][i]["exp_avg"], rtol=0, atol=0)
    # the RNG continues as it did after the save
    torch.testing.assert_close(torch.rand(3), expected_rand, rtol=0, atol=0)
    assert np.random.rand(2).tolist() == expected_np.tolist()
    assert random.random() == expected_py


def test_loads_with_weights_only(tmp_path, monkeypatch):
    model = PlainNet(width=4)
    path = ck.save_checkpoint(tmp_path / "c.pt", model=model, model_config=CONFIG, topology_hash="h", epoch=0)
    seen = {}
    real = torch.load

    def spy(*a, **kw):
        seen.update(kw)
        return real(*a, **kw)

    monkeypatch.setattr(torch, "load", spy)
    ck.load_checkpoint(path)
    assert seen.get("weights_only") is True


class Evil:
    def __reduce__(self):
        return (print, ("this must never run",))


def test_refuses_pickled_objects_and_garbage(tmp_path):
    evil = tmp_path / "evil.pt"
    torch.save({"format": 1, "model": {}, "x": Evil()}, evil)
    with pytest.raises(ck.CheckpointError, match="pickled Python objects") as refused:
        ck.load_checkpoint(evil)
    assert "weights_only" not in str(refused.value)  # never torch's advice to load it unsafely
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ck.CheckpointError, match="not a torch file"):
        ck.load_checkpoint(junk)
    plain = tmp_path / "plain.pt"
    torch.save({"a": torch.zeros(1)}, plain)
    with pytest.raises(ck.CheckpointError, match="not an eqhand checkpoint"):
        ck.load_checkpoint(plain)
    with pytest.raises(ck.CheckpointError, match="not found"):
        ck.load_checkpoint(tmp_path / "missing.pt")
    with pytest.raises(ck.CheckpointError, match="JSON-able"):
        ck.make_checkpoint(model=PlainNet(4), model_config={"f": object()}, topology_hash="h", epoch=0)


def test_a_failed_write_leaves_the_previous_file(tmp_path, monkeypatch):
    model = PlainNet(width=4)
    path = ck.save_checkpoint(tmp_path / "latest.pt", model=model, model_config=CONFIG, topology_hash="h", epoch=1)
    before = path.read_bytes()

    def crash(obj, fh, *a, **kw):
        fh.write(b"half a file")
        raise KeyboardInterrupt("killed mid-write")

    monkeypatch.setattr(torch, "save", crash)
    with pytest.raises(KeyboardInterrupt):
        ck.save_checkpoint(path, model=model, model_config=CONFIG, topology_hash="h", epoch=2)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["latest.pt"]  # no temporary file left behind
    monkeypatch.undo()
    assert ck.load_checkpoint(path)["epoch"] == 1


def test_directory_loads_best_then_latest(tmp_path):
    model = PlainNet(width=4)
    ck.save_checkpoint(tmp_path / ck.LATEST, model=model, model_config=CONFIG, topology_hash="h", epoch=5)
    assert ck.load_checkpoint(tmp_path)["epoch"] == 5
    ck.save_checkpoint(tmp_path / ck.BEST, model=model, model_config=CONFIG, topology_hash="h", epoch=4)
    assert ck.load_checkpoint(tmp_path)["epoch"] == 4
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ck.CheckpointError, match="no checkpoint in directory"):
        ck.load_checkpoint(empty)


def test_mismatches_are_refused_with_the_reason(tmp_path):
    model = PlainNet(width=4)
    path = ck.save_checkpoint(tmp_path / "c.pt", model=model, model_config=CONFIG, topology_hash="mesh-A", epoch=1)
    loaded = ck.load_checkpoint(path)
    target = PlainNet(width=4)
    before = {k: v.clone() for k, v in target.state_dict().items()}
    with pytest.raises(ck.CheckpointMismatch, match=r"topology hash 'mesh-A'.*'mesh-B'"):
        ck.restore(loaded, target, topology_hash="mesh-B", model_config=CONFIG)
    with pytest.raises(ck.CheckpointMismatch, match=r"overrides.width: checkpoint has 4, model has 8"):
        ck.restore(loaded, target, topology_hash="mesh-A", model_config={**CONFIG, "overrides": {"width": 8}})
    with pytest.raises(ck.CheckpointMismatch, match=r"checkpoint shape \(4, 3, 3, 3\), model shape \(8, 3, 3, 3\)"):
        ck.restore(loaded, PlainNet(width=8), topology_hash="mesh-A")
    for k, v in target.state_dict().items():  # refused before anything was changed
        torch.testing.assert_close(v, before[k], rtol=0, atol=0)


def test_written_files_get_the_usual_mode(tmp_path):
    import os

    mask = os.umask(0o022)
    try:
        path = ck.save_checkpoint(tmp_path / "c.pt", model=PlainNet(4), model_config=CONFIG, topology_hash="h", epoch=0)
        assert path.stat().st_mode & 0o777 == 0o644  # not mkstemp's 0o600
    finally:
        os.umask(mask)
