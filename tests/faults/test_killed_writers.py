"""kill -9 at random points of every writing command, then the same command (issue 21).

Each case: the command is started into a fresh folder and killed with SIGKILL after a random share
of the time its reference run took; then the same command runs again. It must exit 0 and leave
exactly what an uninterrupted run leaves (same files, same bytes or same tensors; no temporary file,
no lock). ``train`` is always given ``--resume`` (with nothing to resume it starts at epoch 0), so
the same command continues a killed run; its weights must equal the uninterrupted run's bit for bit.
"""

from __future__ import annotations

import random

import pytest

from conftest import POINTS, SEED, THOROUGH, comparable, reference_report, same_weights, temporaries

#: eqcheck report renders for tens of seconds on two busy cores: the thorough form only.
KINDS = ["synth", "train", "predict", "eval", "compare", "grid"] + (["report"] if THOROUGH else [])
CASES = [(kind, k) for kind in KINDS for k in range(POINTS)]


@pytest.mark.parametrize("kind, k", CASES, ids=[f"{kind}-{k}" for kind, k in CASES])
def test_killed_then_rerun_equals_an_uninterrupted_run(server, world, tmp_path, kind, k, record):
    if kind == "report":
        reference_report(server, world)
    share = random.Random(f"{SEED}-{kind}-{k}").uniform(0.02, 0.98)
    out = tmp_path / "out"
    argv = world.argv(kind, out)
    killed = server.run_killed(argv, world.root, share * world.timings[kind], cli=world.cli(kind))
    assert killed.rc in (-9, 0), f"exit {killed.rc} before the kill:\n{killed.stderr}"
    again = server.run(argv, world.root, cli=world.cli(kind)).ok()
    assert "Traceback" not in again.stderr
    assert comparable(kind, out) == comparable(kind, world.reference(kind))
    if kind == "train":
        for name in ("latest.pt", "best.pt"):
            assert same_weights(out / name, world.run / name), f"{name} differs from the uninterrupted run's"
    assert temporaries(out) == [] and not (out / ".eqhand-lock").exists()
    note = next((line for line in again.lines() if "took over the lock" in line), "")
    record(f"{killed.rc} then {again.rc}", note or "(no error)",
           f"killed at {share:.0%} of the reference run; the rerun's output equals an uninterrupted run's"
           + (" (tensors bit for bit, log)" if kind == "train" else " (every file's bytes)" if kind != "compare"
              else " (tables, timestamps aside)") + "; no temporary, no lock left")
