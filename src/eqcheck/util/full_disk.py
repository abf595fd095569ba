"""A write the storage refuses (a full disk, an exceeded quota, a read-only file system) is the user's to fix.

:func:`storage_error` recognises such a failure in what a write raised and returns a
:class:`StorageError` naming the mount point, the file, the space the write needed and the space
left, in one line::

    no space left on /mnt/tiny (tmpfs) writing /mnt/tiny/run/latest.pt (needs about 3.8 MB; 0.9 MB free);
    free space there or choose another output folder

It recognises ``OSError`` with ``errno`` ``ENOSPC``, ``EDQUOT`` or ``EROFS`` (also as the cause or
context of another exception), and torch's writer failures (``RuntimeError: [enforce fail at
inline_container.cc:...] unexpected pos ...`` or ``... file write failed``), which hide the
``OSError``: those count when one of their chained exceptions is such an ``OSError`` or, without one,
when the folder has less free space than the write needed. Anything else is not a storage error
(``None``): a bug must not be reported as a full disk.

Identity: ``storage_error(exc, path) is not None`` ⇔ the failure is the storage's, and then
``str(result)`` is one line and ``result.errno in STORAGE_ERRNOS``. ``StorageError`` is an
``OSError`` with ``filename`` set, so both packages' error boundaries take it for an environment
error (exit status 2); it survives pickling (a worker process's error reaches its parent intact).
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

__all__ = ["STORAGE_ERRNOS", "StorageError", "storage_error", "mount_point", "format_mb"]

#: The errno values of a storage that refuses writes, and how the message starts for each.
STORAGE_ERRNOS = {errno.ENOSPC: "no space left on", errno.EDQUOT: "disk quota exceeded on",
                  errno.EROFS: "read-only file system"}

_TORCH_WRITER = ("inline_container.cc", "PytorchStreamWriter")
_TORCH_WRITE_FAILED = ("unexpected pos", "file write failed", "failed writing")


class StorageError(OSError):
    """The storage refused a write of ``filename``; ``str(exc)`` is the one-line message."""

    def __init__(self, errnum: int, filename: str, message: str) -> None:
        super().__init__(errnum, os.strerror(errnum), filename)
        self.message = message

    def __str__(self) -> str:
        return self.message

    def __reduce__(self):  # OSError's own reduce would call __init__ with (errno, strerror)
        return (type(self), (self.errno, self.filename, self.message))


def format_mb(n: float) -> str:
    """``n`` bytes in megabytes (10^6), with two significant digits below 10 MB."""
    mb = n / 1e6
    return f"{mb:.0f} MB" if mb >= 10 else f"{mb:.2g} MB"


def mount_point(path: str | os.PathLike) -> tuple[str, str]:
    """``(mount point, file system type)`` of the file system holding ``path`` (its nearest existing
    parent); the type is ``""`` where ``/proc/mounts`` does not say."""
    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        dev = p.stat().st_dev
        while p != p.parent and p.parent.stat().st_dev == dev:
            p = p.parent
    except OSError:
        return str(p), ""
    kind = ""
    try:
        with open("/proc/mounts", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                parts = line.split()
                if len(parts) >= 3 and parts[1].replace("\\040", " ") == str(p):
                    kind = parts[2]  # the last line for a mount point is the one in force
    except OSError:
        pass
    return str(p), kind


def _chain(exc: BaseException):
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        yield exc
        exc = exc.__cause__ or exc.__context__


def _free(path: Path) -> int | None:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return shutil.disk_usage(p).free
    except OSError:
        return None


def _errno_of(exc: BaseException, folder: Path, needed: int | None) -> int | None:
    for e in _chain(exc):
        if isinstance(e, OSError) and e.errno in STORAGE_ERRNOS:
            return e.errno
    text = str(exc)
    if isinstance(exc, RuntimeError) and any(t in text for t in _TORCH_WRITER) \
            and any(t in text for t in _TORCH_WRITE_FAILED):
        free = _free(folder)
        if free is not None and (free == 0 or (needed is not None and free < needed)):
            return errno.ENOSPC
    return None


def storage_error(exc: BaseException, path: str | os.PathLike | None = None, needed: int | None = None,
                  written: int | None = None) -> StorageError | None:
    """The :class:`StorageError` for ``exc`` raised while writing ``path``, or ``None`` when ``exc``
    is not the storage's refusal (see the module docstring).

    ``needed``: the bytes the write needed when known; else ``written`` (bytes already written when
    it failed) gives a lower bound. ``path=None``: the failing file is unknown (the error boundary of
    a command line; then the file named by the ``OSError``, if any, is used).
    """
    if isinstance(exc, StorageError):
        return exc
    if path is None:
        path = next((e.filename for e in _chain(exc) if isinstance(e, OSError) and e.filename), None)
    target = Path(os.path.abspath(path)) if path is not None else Path.cwd()
    folder = target.parent if path is not None else target
    num = _errno_of(exc, folder, needed)
    if num is None:
        return None
    where, kind = mount_point(folder)
    device = f"{where} ({kind})" if kind else where
    what = f"writing {target}" if path is not None else "writing a file"
    if num == errno.EROFS:
        return StorageError(num, str(target), f"{STORAGE_ERRNOS[num]} {device}: cannot write {target if path else 'there'}; "
                                              "choose another output folder, or remount it read-write")
    free = _free(folder)
    sizes = []
    if needed is not None:
        sizes.append(f"needs about {format_mb(needed)}")
    elif written:
        sizes.append(f"needs more than {format_mb(written)}")
    if free is not None:
        sizes.append(f"{format_mb(free)} free")
    size = f" ({'; '.join(sizes)})" if sizes else ""
    fix = "free space there or choose another output folder"
    if num == errno.EDQUOT:
        fix = "free space within your quota or choose another output folder"
    return StorageError(num, str(target), f"{STORAGE_ERRNOS[num]} {device} {what}{size}; {fix}")
