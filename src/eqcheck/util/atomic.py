"""Atomic file writes: a reader of ``path`` sees the old file or the new one, never half of one.

The one helper both packages use (eqhand depends on eqcheck, so it lives here). A write goes to a
temporary file in the same folder (same file system, so the rename is atomic), is flushed (and
fsynced when asked), then ``os.replace``\\ d over ``path``; on any failure the temporary file is
removed and ``path`` is untouched. The new file gets the mode a plain ``open()`` would give
(``0o666`` minus the umask), not ``mkstemp``'s ``0o600``. Missing parent folders are created.
A write the storage refuses (a full disk, a quota, a read-only file system; torch's writer errors
included) raises :class:`eqcheck.util.full_disk.StorageError`, one line naming the device, the file
and the space needed and free, after the temporary file is removed.

>>> p = atomic_write_text(Path(tempfile.mkdtemp()) / "a.txt", "hello")
>>> p.read_text()
'hello'
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from eqcheck.util.full_disk import storage_error

__all__ = ["atomic_open", "atomic_write_bytes", "atomic_write_text", "temp_file"]


def temp_file(prefix: str, suffix: str, dir: str | os.PathLike) -> tuple[int, str]:
    """``tempfile.mkstemp`` in ``dir`` with the mode a plain ``open()`` would give (0o666 minus the umask)."""
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=dir)
    mask = os.umask(0)
    os.umask(mask)
    os.fchmod(fd, 0o666 & ~mask)
    return fd, tmp


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", *, encoding: str | None = None,
                fsync: bool = False, size_hint: int | None = None) -> Iterator[IO[Any]]:
    """``with atomic_open(path, "wb") as fh: ...``: ``path`` is replaced when the block ends without error.

    ``size_hint``: the bytes the write will need, when known (it goes into a full disk's message).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes whole files: mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = temp_file(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        full = storage_error(exc, path, size_hint)
        if full is None:
            raise
        raise full from exc
    try:
        with os.fdopen(fd, mode, encoding=encoding if mode == "w" else None) as fh:
            yield fh
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        written = _size(tmp)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        full = storage_error(exc, path, size_hint, written) if isinstance(exc, Exception) else None
        if full is None:
            raise
        raise full from exc


def _size(path: str) -> int | None:
    try:
        return os.stat(path).st_size
    except OSError:
        return None


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, fsync: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    with atomic_open(path, "wb", fsync=fsync, size_hint=len(data)) as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str, *, encoding: str | None = "utf-8",
                      fsync: bool = False) -> Path:
    """Write ``text`` to ``path`` atomically; returns ``path``."""
    needed = len(text.encode(encoding or "utf-8", "replace"))
    with atomic_open(path, "w", encoding=encoding, fsync=fsync, size_hint=needed) as fh:
        fh.write(text)
    return Path(path)
