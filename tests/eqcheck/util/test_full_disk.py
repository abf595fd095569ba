"""A write the storage refuses is one line naming the device, the file and the space (issue 21).

On a real 2 MB tmpfs where this process may mount one (root here); elsewhere those tests are skipped
with the reason, and the classification is still tested with raised errors.
"""

import errno
import pickle
import subprocess

import pytest
import torch

from eqcheck.util.atomic import atomic_open, atomic_write_bytes, atomic_write_text
from eqcheck.util.full_disk import StorageError, format_mb, mount_point, storage_error


@pytest.fixture
def tiny_disk(mount_tmpfs):
    return mount_tmpfs("2m")


def test_a_full_tmpfs_gives_one_line_and_keeps_the_old_file(tiny_disk):
    target = tiny_disk / "run" / "a.bin"
    atomic_write_bytes(target, b"old")
    with pytest.raises(StorageError) as caught:
        atomic_write_bytes(target, b"x" * 3_000_000)
    msg = str(caught.value)
    assert "\n" not in msg and caught.value.errno == errno.ENOSPC and caught.value.filename == str(target)
    assert msg.startswith(f"no space left on {tiny_disk} (tmpfs) writing {target} (needs about 3 MB; ")
    assert msg.endswith("MB free); free space there or choose another output folder")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in target.parent.iterdir()) == ["a.bin"]  # no temporary left


def test_torch_writer_failures_and_streamed_text_are_storage_errors(tiny_disk):
    with pytest.raises(StorageError, match=r"no space left on .* writing .*w.pt \(needs about 4 MB; .* free\)") as caught:
        with atomic_open(tiny_disk / "w.pt", "wb", size_hint=4_000_000) as fh:
            torch.save({"x": torch.zeros(1_000_000)}, fh)
    assert isinstance(caught.value.__cause__, RuntimeError)  # torch's "[enforce fail ...] unexpected pos"
    with pytest.raises(StorageError, match=r"writing .*t.txt \((needs more than|needs about) "):
        with atomic_open(tiny_disk / "t.txt", "w") as fh:
            for _ in range(40_000):
                fh.write("y" * 100)
    assert list(tiny_disk.iterdir()) == []


def test_a_read_only_file_system(tiny_disk):
    subprocess.run(["mount", "-o", "remount,ro", str(tiny_disk)], check=True)
    with pytest.raises(StorageError, match=rf"read-only file system {tiny_disk} \(tmpfs\): cannot write .*r.txt; "
                                           "choose another output folder, or remount it read-write"):
        atomic_write_text(tiny_disk / "r.txt", "hello")


def test_classification_without_a_mount(tmp_path):
    path = tmp_path / "f.json"
    assert storage_error(ValueError("no"), path) is None
    assert storage_error(OSError(errno.EACCES, "Permission denied"), path) is None
    quota = storage_error(OSError(errno.EDQUOT, "Disk quota exceeded"), path, needed=5_000_000)
    assert str(quota).startswith(f"disk quota exceeded on {mount_point(tmp_path)[0]}")
    assert "writing " + str(path) + " (needs about 5 MB; " in str(quota)
    # torch's writer error hides the OSError: it counts only when the OSError is chained to it ...
    try:
        try:
            raise OSError(errno.ENOSPC, "No space left on device")
        except OSError:
            raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 704 vs 598")
    except RuntimeError as exc:
        assert storage_error(exc, path).errno == errno.ENOSPC
    # ... or when the folder really lacks the space; on a disk with room it is not a full disk
    bare = RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 704 vs 598")
    assert storage_error(bare, path, needed=1) is None
    assert storage_error(bare, path, needed=10**18).errno == errno.ENOSPC
    # a failure with no file known (an error boundary) names the OSError's file or says "a file"
    assert "writing a file" in str(storage_error(OSError(errno.ENOSPC, "No space left on device")))


def test_storage_errors_survive_pickling_and_format_mb():
    err = StorageError(errno.ENOSPC, "/x/y", "no space left on / writing /x/y")
    back = pickle.loads(pickle.dumps(err))
    assert (type(back), back.errno, back.filename, str(back)) == (StorageError, errno.ENOSPC, "/x/y", str(err))
    assert [format_mb(n) for n in (1234, 950_000, 3_000_000, 42_400_000)] == ["0.0012 MB", "0.95 MB", "3 MB", "42 MB"]
