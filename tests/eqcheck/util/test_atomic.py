"""eqcheck.util.atomic: whole-file writes replace the target only on success, with the usual file mode."""

import os

import pytest

from eqcheck.util.atomic import atomic_open, atomic_write_bytes, atomic_write_text


def test_writes_replace_the_file_with_the_usual_mode(tmp_path):
    p = atomic_write_text(tmp_path / "sub" / "a.txt", "one")
    assert p.read_text() == "one"
    atomic_write_bytes(p, b"two", fsync=True)
    assert p.read_bytes() == b"two"
    mask = os.umask(0)
    os.umask(mask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~mask
    assert sorted(x.name for x in p.parent.iterdir()) == ["a.txt"]  # no temporary left


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    p = atomic_write_text(tmp_path / "a.txt", "old")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_open(p, "w") as fh:
            fh.write("half of the new")
            raise RuntimeError("boom")
    assert p.read_text() == "old" and sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]
    # negative control: a plain open() truncates the old content before the failure
    with pytest.raises(RuntimeError):
        with open(p, "w") as fh:
            fh.write("half")
            raise RuntimeError("boom")
    assert p.read_text() == "half"


def test_only_whole_file_modes():
    with pytest.raises(ValueError, match="mode must be"):
        with atomic_open("x", "a"):
            pass
