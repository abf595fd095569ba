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


# ---------------------------------------------------------------------------------------------
# damage (issue 21): the checksum, the zip's CRC, old checkpoints without a checksum, resume's fallback

def _flip_bytes_of(path, tensor, n=16):
    """Flip ``n`` bytes inside ``tensor``'s stored bytes in the file at ``path`` (found by content)."""
    raw = bytearray(path.read_bytes())
    data = tensor.contiguous().view(torch.uint8).numpy().tobytes()
    at = raw.find(data)
    assert at >= 0 and raw.find(data, at + 1) < 0, "the tensor's bytes must occur once"
    for i in range(at + 8, at + 8 + n):
        raw[i] ^= 0xFF
    path.write_bytes(bytes(raw))


def _saved(tmp_path, name="latest.pt", epoch=1):
    torch.manual_seed(0)
    model = PlainNet(width=4)
    opt, sched = make_state(model)
    return ck.save_checkpoint(tmp_path / name, model=model, model_config=CONFIG, topology_hash="h", epoch=epoch,
                              optimizer=opt, scheduler=sched), model, opt


def test_flipped_bytes_in_a_weight_or_the_adam_state_are_refused_naming_the_key(tmp_path):
    path, model, opt = _saved(tmp_path)
    assert ck.load_checkpoint(path)["digest"]["format"] == "sha256-per-leaf/1"
    good = path.read_bytes()
    _flip_bytes_of(path, model.basis.detach())
    with pytest.raises(ck.CheckpointDamaged, match=r"c?latest.pt is damaged: key 'model.basis' does not match the "
                                                   r"checksum stored when it was saved; restore it"):
        ck.load_checkpoint(path)
    path.write_bytes(good)
    state = opt.state_dict()["state"]
    k = max(state, key=lambda i: state[i]["exp_avg"].unique().numel())  # a state tensor of varied values
    _flip_bytes_of(path, state[k]["exp_avg"])
    with pytest.raises(ck.CheckpointDamaged, match=rf"key 'optimizer.state.{k}.exp_avg' does not match"):
        ck.load_checkpoint(path)


def test_a_changed_value_or_a_checkpoint_that_no_longer_loads_is_refused_as_damaged(tmp_path):
    path, _, _ = _saved(tmp_path)
    raw = path.read_bytes()
    obj = torch.load(path, weights_only=True)
    obj["train_config"] = {"lr": 5.0}  # a value changed behind the checksum's back
    torch.save(obj, tmp_path / "edited.pt")
    with pytest.raises(ck.CheckpointDamaged, match=r"key 'train_config' does not match"):
        ck.load_checkpoint(tmp_path / "edited.pt")
    at = raw.find(b"data.pkl") + 200  # inside the pickle: torch may fail to load it; the CRC tells why
    (tmp_path / "pkl.pt").write_bytes(raw[:at] + bytes([raw[at] ^ 0x55]) + raw[at + 1:])
    with pytest.raises(ck.CheckpointError, match=r"damaged|not a torch file|not a usable"):
        ck.load_checkpoint(tmp_path / "pkl.pt")


def test_a_checkpoint_without_a_checksum_loads_with_one_notice(tmp_path):
    path, _, _ = _saved(tmp_path)
    obj = torch.load(path, weights_only=True)
    del obj["digest"]
    torch.save(obj, tmp_path / "old.pt")
    notes = []
    assert ck.load_checkpoint(tmp_path / "old.pt", notice=notes.append)["epoch"] == 1
    ck.load_checkpoint(tmp_path / "old.pt", notice=notes.append)
    assert len(notes) == 1 and "has no checksum" in notes[0] and "old.pt" in notes[0]


def test_resume_falls_back_to_a_best_that_verifies_and_says_so(tmp_path):
    latest, model, _ = _saved(tmp_path, ck.LATEST, epoch=5)
    _saved(tmp_path, ck.BEST, epoch=3)
    notes = []
    assert ck.resume_checkpoint(tmp_path, notice=notes.append)["epoch"] == 5 and notes == []
    _flip_bytes_of(latest, model.basis.detach())
    ckpt = ck.resume_checkpoint(tmp_path, notice=notes.append)
    assert ckpt["epoch"] == 3 and ckpt["path"].endswith(ck.BEST)
    assert len(notes) == 1 and "resuming from" in notes[0] and "best.pt (epoch 3), which verifies" in notes[0]
    # a best.pt without a checksum cannot be verified: no fallback, both files named
    obj = torch.load(tmp_path / ck.BEST, weights_only=True)
    del obj["digest"]
    torch.save(obj, tmp_path / ck.BEST)
    with pytest.raises(ck.CheckpointError, match=r"cannot resume from .*latest.pt: .*damaged.*; nor from .*best.pt: "
                                                 r".*has no checksum"):
        ck.resume_checkpoint(tmp_path, notice=notes.append)
    (tmp_path / ck.BEST).unlink()
    with pytest.raises(ck.CheckpointError, match=r"no best.pt to fall back to"):
        ck.resume_checkpoint(tmp_path)
    assert ck.resume_checkpoint(tmp_path / "nothing-here") is None
