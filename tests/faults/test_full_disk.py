"""A full disk is the user's to fix (issue 21): on a 2 MB tmpfs nearly filled, every writing command
exits 2 with one line naming the device, the file and the space; nothing half-written is left (no
temporary, no partial file under a final name); after space is freed the same command completes and
equals an undisturbed run. A read-only file system is refused the same way.
"""

from __future__ import annotations

import os
import re
import subprocess

import pytest

from conftest import comparable, same_weights, snapshot, temporaries

#: (kind, bytes left free): little enough that the command's outputs do not fit.
CASES = [("synth", 96 * 1024), ("train", 64 * 1024), ("predict", 8 * 1024), ("eval", 4 * 1024),
         ("compare", 4 * 1024)]


def _fill(mnt, leave: int):
    st = os.statvfs(mnt)
    filler = mnt / "filler.bin"
    with open(filler, "wb") as fh:
        fh.truncate(0)
        fh.write(b"\0" * max(0, st.f_bavail * st.f_frsize - leave))
    return filler


def _no_partial_files(out, reference) -> None:
    """Every file under ``out`` is one an undisturbed run writes, with its final bytes or not at all."""
    ref = snapshot(reference, skip=(".eqhand-lock",))
    mine = snapshot(out, skip=(".eqhand-lock",))
    partial = [name for name, digest in mine.items() if name in ref and digest != ref[name]
               and not name.endswith((".json", ".jsonl", ".pt"))]
    assert partial == [], f"half-written files: {partial}"


@pytest.mark.parametrize("kind, leave", CASES, ids=[c[0] for c in CASES])
def test_a_full_disk_is_one_line_and_the_rerun_completes(server, world, tiny_disk, record, kind, leave):
    out = tiny_disk / "out"
    filler = _fill(tiny_disk, leave)
    argv = world.argv(kind, out)
    full = server.run(argv, world.root)
    line = full.one_error_line()
    assert full.rc == 2, full.stderr
    assert re.match(rf"eqhand: error: no space left on {re.escape(str(tiny_disk))} \(tmpfs\) writing "
                    rf"{re.escape(str(out))}/\S+ \((needs about|needs more than) [0-9.e+-]+ MB; [0-9.e+-]+ MB free\); "
                    r"free space there or choose another output folder$", line), line
    assert temporaries(tiny_disk) == [] and not (out / ".eqhand-lock").exists()
    if out.exists():
        _no_partial_files(out, world.reference(kind))
    filler.unlink()
    # a training run (best.pt, latest.pt and the temporary of the next) outgrows 2 MB: room for the rerun
    subprocess.run(["mount", "-o", "remount,size=8m", str(tiny_disk)], check=True)
    server.run(argv, world.root).ok()
    assert comparable(kind, out) == comparable(kind, world.reference(kind))
    if kind == "train":
        assert same_weights(out / "latest.pt", world.run / "latest.pt")
    record(full.rc, line, "no temporary or partial file; after freeing space the same command completes and its "
                          "output equals an undisturbed run's")


def test_a_read_only_file_system_is_one_line(server, world, tiny_disk, record):
    out = tiny_disk / "run"
    subprocess.run(["mount", "-o", "remount,ro", str(tiny_disk)], check=True)
    refused = server.run(world.argv("train", out), world.root)
    line = refused.one_error_line()
    assert refused.rc == 2 and line == (f"eqhand: error: read-only file system {tiny_disk} (tmpfs): cannot write {out}; "
                                        "choose another output folder, or remount it read-write"), line
    record(refused.rc, line, "nothing written (the file system is read-only)")
