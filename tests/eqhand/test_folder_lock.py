"""One writer per folder (eqhand.folder_lock, issue 21): a second holder is refused naming the first,
a dead holder's lock is taken over with a notice, and a refused command leaves nothing behind."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from eqhand.errors import EqhandError, OutputError
from eqhand.folder_lock import LOCK_NAME, FolderBusy, hold_folder, holder_of

HOLDER = textwrap.dedent("""
    import sys, time
    from eqhand.folder_lock import hold_folder
    with hold_folder(sys.argv[1], command="eqhand train --model mlp --out R"):
        print("held", flush=True)
        time.sleep(120)
""")


@pytest.fixture
def other_holder(tmp_path):
    """A live process holding ``tmp_path / "run"``."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path / "run")], stdout=subprocess.PIPE,
                            text=True, env=env)
    assert proc.stdout.readline().strip() == "held"
    yield proc
    proc.kill()
    proc.wait()
    proc.stdout.close()


def test_a_second_holder_is_refused_naming_the_first(tmp_path, other_holder):
    with pytest.raises(FolderBusy) as refused:
        with hold_folder(tmp_path / "run", option="--out"):
            pytest.fail("entered a folder another process holds")
    msg = str(refused.value)
    assert isinstance(refused.value, EqhandError) and "\n" not in msg
    assert msg.startswith(f"--out {tmp_path / 'run'} is in use by another eqhand process: pid {other_holder.pid} "
                          f"(`eqhand train --model mlp --out R`, since ")
    assert msg.endswith("wait for it to finish, or choose another --out; nothing was changed")
    assert holder_of(tmp_path / "run")["pid"] == other_holder.pid  # the holder's record is untouched


def test_a_killed_holders_lock_is_taken_over_with_a_notice(tmp_path, other_holder):
    other_holder.send_signal(signal.SIGKILL)
    other_holder.wait()
    assert (tmp_path / "run" / LOCK_NAME).is_file()  # kill -9 leaves the file; the kernel dropped the lock
    notes = []
    with hold_folder(tmp_path / "run", notice=notes.append) as folder:
        assert holder_of(folder)["pid"] == os.getpid()
    assert len(notes) == 1 and f"from pid {other_holder.pid} (`eqhand train --model mlp --out R`" in notes[0]
    assert notes[0].endswith("which is no longer running")
    assert not (tmp_path / "run" / LOCK_NAME).exists()  # released: the file goes


def test_reentrant_in_one_process_and_released_after(tmp_path):
    with hold_folder(tmp_path / "r") as outer:
        with hold_folder(tmp_path / "r"):
            assert holder_of(outer)["pid"] == os.getpid()
        assert (outer / LOCK_NAME).is_file()  # the inner release keeps the outer hold
    assert list(outer.iterdir()) == []


def test_a_refused_command_leaves_no_folder_and_no_record(tmp_path):
    new = tmp_path / "a" / "b" / "run"
    with pytest.raises(ValueError):
        with hold_folder(new):
            (new / ".eqhand-train.json").write_text(json.dumps({"written": ["latest.pt", "log.jsonl"]}))
            raise ValueError("refused after the record was written")
    assert list(tmp_path.iterdir()) == []  # the folders this call created went with it
    old = tmp_path / "old"
    old.mkdir()
    (old / ".eqhand-predict.json").write_text(json.dumps({"written": ["x.ply"]}))
    (old / "notes.txt").write_text("mine")
    with pytest.raises(KeyboardInterrupt):
        with hold_folder(old):
            (old / ".eqhand-train.json").write_text(json.dumps({"written": ["latest.pt"]}))
            raise KeyboardInterrupt
    assert sorted(p.name for p in old.iterdir()) == [".eqhand-predict.json", "notes.txt"]  # older files are kept
    with pytest.raises(ValueError):
        with hold_folder(old):
            (old / "latest.pt").write_bytes(b"work done")
            (old / ".eqhand-train.json").write_text(json.dumps({"written": ["latest.pt"]}))
            raise ValueError("failed after writing")
    assert (old / ".eqhand-train.json").is_file()  # it lists a file that exists: work, not debris


def test_a_file_or_an_unwritable_path_is_an_output_error(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match=r"-o .*f is a file; expected a folder"):
        with hold_folder(tmp_path / "f", option="-o"):
            pass
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o555)
        with pytest.raises(OutputError, match="cannot write there"):
            with hold_folder(ro / "out"):
                pass


def test_the_lock_is_released_when_the_holder_exits(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    script = HOLDER.replace("time.sleep(120)", "pass")
    subprocess.run([sys.executable, "-c", script, str(tmp_path / "run")], check=True, env=env, capture_output=True)
    t0 = time.monotonic()
    with hold_folder(tmp_path / "run", notice=pytest.fail):
        pass
    assert time.monotonic() - t0 < 60  # never waits for a lock
