"""Flipped bits in every file kind the project reads (issue 21): never trusted silently.

A random bit of a copy of the file is flipped, then the command that reads it runs. Two outcomes
are allowed: exit 2 with one line naming the damaged file (or the folder it is in), writing nothing;
or exit 0 with exactly the output of the undamaged file (the bit was one the command never reads,
e.g. a field of a manifest no loader uses). A command that exits 0 with another output, or 1,
fails the case. The damaged input is never changed by the command that refuses it.
"""

from __future__ import annotations

import json
import random
import shutil

import pytest

from conftest import POINTS, SEED, snapshot

#: file kind -> (the file, relative to its copied folder; the copied folder, from the world)
FILES = {"checkpoint": ("best.pt", "run"), "manifest": ("val/manifest.json", "ds"),
         "dataset.json": ("dataset.json", "ds"), "results.json": ("results.json", None),
         "npz": ("val/00000.npz", "ds"), "png": ("val/00000.png", "ds")}
CASES = [(kind, k) for kind in FILES for k in range(POINTS)]


def flip_bit(path, rng: random.Random) -> tuple[int, int]:
    raw = bytearray(path.read_bytes())
    at, bit = rng.randrange(len(raw)), rng.randrange(8)
    raw[at] ^= 1 << bit
    path.write_bytes(bytes(raw))
    return at, bit


def _eval_output(path):
    doc = json.loads(path.read_text())
    doc.pop("checkpoint")
    return doc


@pytest.mark.parametrize("kind, k", CASES, ids=[f"{kind}-{k}" for kind, k in CASES])
def test_a_flipped_bit_is_refused_or_changes_nothing(server, world, tmp_path, record, kind, k):
    name, folder = FILES[kind]
    src = tmp_path / "src"
    if folder is None:
        src.mkdir()
        shutil.copy(world.root / name, src / name)
    else:
        shutil.copytree(world.root / folder, src)
    at, bit = flip_bit(src / name, random.Random(f"{SEED}-{kind}-{k}"))
    before = snapshot(src)
    out = tmp_path / "out"
    if kind == "results.json":
        argv, cli = ["report", "--results", src / name, "--out", out], "eqcheck"
    elif kind == "dataset.json":
        argv, cli = ["data", "check", "--data", src, "--no-rotations"], "eqhand"
    else:
        ck, data = (src / name, world.ds) if kind == "checkpoint" else (world.run / "best.pt", src)
        argv, cli = ["eval", ck, "--data", data, "--json", out / "eval.json"], "eqhand"
    result = server.run(argv, world.root, cli=cli)
    where = f"bit {bit} of byte {at}"
    if result.rc == 0:
        if kind == "results.json":
            pytest.fail(f"{where}: eqcheck report rendered a damaged results.json")
        if kind == "dataset.json":
            message = "(no problem found: the bit changed nothing data check reads)"
        else:
            assert _eval_output(out / "eval.json") == _eval_output(world.root / "eval" / "eval.json"), where
            message = "(the same results as the undamaged file)"
    else:
        assert result.rc == 2, f"{where}: exit {result.rc}:\n{result.stderr}"
        lines = result.lines()
        if kind == "dataset.json":  # data check lists every problem, one line each, then a count
            assert lines[0].startswith("problem: ") and lines[-1].endswith(f"problem(s) in {src}"), result.stderr
            message = lines[0]
        else:
            message = result.one_error_line()
            prefix = "eqcheck report: " if cli == "eqcheck" else "eqhand: error: "
            assert message.startswith(prefix), message
        assert str(src) in message, f"{where}: the message names neither the file nor its folder: {message}"
        assert not out.exists() or not any(out.iterdir()), f"{where}: a refused command wrote {list(out.iterdir())}"
    assert snapshot(src) == before, f"{where}: the damaged input was changed"
    record(result.rc, message, f"{kind}: {where} flipped; "
           + ("refused, nothing written, the input untouched" if result.rc else "output equal to the undamaged run's"))


def test_sixteen_bytes_in_a_weight_are_refused_naming_the_key(server, world, tmp_path, record):
    import torch

    ck = tmp_path / "best.pt"
    shutil.copy(world.run / "best.pt", ck)
    state = torch.load(ck, weights_only=True)["model"]
    key = max(state, key=lambda n: state[n].numel())
    data = state[key].contiguous().view(torch.uint8).numpy().tobytes()
    raw = bytearray(ck.read_bytes())
    at = raw.find(data)
    assert at >= 0
    for i in range(at + 100, at + 116):
        raw[i] ^= 0xFF
    ck.write_bytes(bytes(raw))
    result = server.run(["eval", ck, "--data", world.ds], world.root)
    line = result.one_error_line()
    assert result.rc == 2 and line.startswith(f"eqhand: error: {ck} is damaged: key 'model.{key}' does not match the "
                                              "checksum stored when it was saved"), line
    record(result.rc, line, "16 bytes flipped inside the largest weight: refused, the damaged key named")


def test_resume_from_a_damaged_latest_falls_back_to_best(server, world, tmp_path, record):
    run = tmp_path / "run"
    shutil.copytree(world.run, run)
    raw = bytearray((run / "latest.pt").read_bytes())
    raw[len(raw) // 2] ^= 0x10
    (run / "latest.pt").write_bytes(bytes(raw))
    result = server.run(world.argv("train", run), world.root).ok()
    notes = [line for line in result.lines() if "resuming from" in line]
    assert len(notes) == 1 and f"resuming from {run / 'best.pt'} (epoch " in notes[0] and "which verifies" in notes[0]
    assert (run / "latest.pt").read_bytes() == (run / "best.pt").read_bytes()  # replaced by the verified copy
    record(result.rc, notes[0], "train --resume: latest.pt damaged, best.pt verifies: resumed from it, latest.pt "
                                "replaced by its copy")
