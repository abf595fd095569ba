"""Two writers in one folder (issue 21): the second is refused at once, naming the first, and changes
nothing; a dead holder's lock is taken over with a notice.

One case runs two real ``train`` commands together (the issue's reproduction). The others hold the
folder from a helper process that records itself as the first writer, so the second command's
refusal does not depend on how fast the first one runs.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest

from conftest import SRC, TRAIN_OPTS, snapshot, same_weights

HOLD = """
import sys, time
from eqhand.folder_lock import hold_folder
with hold_folder(sys.argv[1], command=sys.argv[2]):
    print("held", flush=True)
    time.sleep(300)
"""


@pytest.fixture
def holder():
    """``holder(folder, command)``: a live process holding ``folder``; killed at the end."""
    procs = []

    def start(folder, command):
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), *sys.path])}
        p = subprocess.Popen([sys.executable, "-c", HOLD, str(folder), command], stdout=subprocess.PIPE, text=True,
                             env=env)
        assert p.stdout.readline().strip() == "held"
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.kill()
        p.wait()
        p.stdout.close()


def _wait_for_lock(folder, pid, timeout=120.0):
    from eqhand.folder_lock import holder_of

    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        info = holder_of(folder)
        if info and info.get("pid") == pid:
            return
        time.sleep(0.01)
    pytest.fail(f"pid {pid} never took the lock of {folder}")


def test_two_trains_in_one_folder_the_second_is_refused(server, world, tmp_path, record):
    run = tmp_path / "R"
    first = world.argv("train", run)
    second = ["train", "--model", "mlp", "--data", world.ds, "--out", run, *TRAIN_OPTS, "--seed", "7"]
    ident, pid = server.start(first, world.root)
    _wait_for_lock(run, pid)
    refused = server.run(second, world.root)
    done = server.wait(ident, first).ok()
    line = refused.one_error_line()
    assert refused.rc == 2, refused.stderr
    assert re.match(rf"eqhand: error: --out {re.escape(str(run))} is in use by another eqhand process: pid {pid} "
                    r"\(`eqhand train --model mlp .*`, since .*\); wait for it to finish, or choose another --out; "
                    r"nothing was changed$", line), line
    assert "checkpoints in" in done.stdout
    for name in ("latest.pt", "best.pt"):  # the first run's files are its own, equal to the uninterrupted run's
        assert same_weights(run / name, world.run / name)
    record(refused.rc, line, "the first train exits 0; its checkpoints equal an undisturbed run's bit for bit")


WRITERS = {
    "train": lambda w, out: w.argv("train", out),
    "synth --clean": lambda w, out: ["data", "synth", "--out", out, "--n-train", "4", "--n-val", "1", "--size", "32",
                                     "--workers", "1", "--no-progress", "--clean"],
    "predict": lambda w, out: w.argv("predict", out),
    "compare": lambda w, out: w.argv("compare", out),
}
PRESENT = {"train": "run", "synth --clean": "ds", "predict": "predict", "compare": "compare"}


@pytest.mark.parametrize("kind", list(WRITERS))
def test_a_held_folder_is_refused_and_nothing_changes(server, world, tmp_path, holder, record, kind):
    out = tmp_path / "out"
    shutil.copytree(world.reference(PRESENT[kind]), out)  # a valid output another process is working on
    first = holder(out, "eqhand data synth --out D (the first writer)")
    before = snapshot(out)  # the holder's lock file included: the refused command leaves it alone too
    refused = server.run(WRITERS[kind](world, out), world.root)
    line = refused.one_error_line()
    option = "-o" if kind == "predict" else "--out"
    assert refused.rc == 2 and line.startswith(f"eqhand: error: {option} {out} is in use by another eqhand process: "
                                               f"pid {first.pid} (`eqhand data synth --out D (the first writer)`"), line
    assert snapshot(out) == before  # --clean deleted nothing; nothing was written
    record(refused.rc, line, "refused before any change: every file's bytes as before (--clean deleted nothing)")


def test_compare_is_refused_when_one_of_its_run_folders_is_held(server, world, tmp_path, holder, record):
    runs = tmp_path / "runs"
    shutil.copytree(world.root / "runs", runs)
    first = holder(runs / "cpu" / "mlp", "eqhand train --model mlp --out runs/cpu/mlp")
    argv = [a if a != world.root / "runs" else runs for a in world.argv("compare", tmp_path / "tables")]
    refused = server.run(argv, world.root)
    line = refused.one_error_line()
    assert refused.rc == 2 and f"--runs {runs / 'cpu' / 'mlp'} is in use by another eqhand process: pid {first.pid}" \
        in line, line
    assert not (tmp_path / "tables").exists()  # the refused compare left no folder behind
    record(refused.rc, line, "no tables folder left behind")


def test_a_dead_holders_lock_is_taken_over_with_a_notice(server, world, tmp_path, holder, record):
    out = tmp_path / "out"
    first = holder(out, "eqhand train --model mlp --out R")
    first.send_signal(signal.SIGKILL)
    first.wait()
    result = server.run(world.argv("train", out), world.root).ok()
    notes = [line for line in result.lines() if "took over the lock" in line]
    assert notes == [f"eqhand: note: took over the lock of {out} from pid {first.pid} (`eqhand train --model mlp "
                     f"--out R`, since {notes[0].split('since ')[1].split(')')[0]}), which is no longer running"]
    assert same_weights(out / "latest.pt", world.run / "latest.pt") and not (out / ".eqhand-lock").exists()
    record(result.rc, notes[0], "the run completes and equals an undisturbed run; the lock file is gone after it")
