"""One writer per folder: the exclusive lock a command holds on its output folder for its whole run.

``with hold_folder(out, option="--out"):`` takes ``fcntl.flock(LOCK_EX | LOCK_NB)`` on
``out/.eqhand-lock``, a file holding the holder's pid, command line and start time (JSON). A second
process that asks for the same folder gets :class:`FolderBusy` at once (one line naming the other
process; exit status 2), before it changes anything, so two ``train --out R`` never mix their files
and ``data synth --clean`` never deletes what another live process is writing. The kernel drops the
lock of a process that dies, however it dies: the next command finds the file of a dead holder,
takes the lock over and says so. The lock file is removed when the folder is released.

**Nothing left behind by a refused command.** When the block ends with an exception, the output
records (``.eqhand-*.json``, :mod:`eqhand.outputs`) that appeared during it and list no file that
exists are removed, and so are the folders it created, if they are empty.

Identity: at any moment at most one live process is inside ``hold_folder`` for a given folder (on a
file system with ``flock``: local disks and tmpfs; NFS only where its locks work). The lock is
re-entrant within a process (``compare`` holds a run folder that ``train`` asks for again).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shlex
import socket
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from eqcheck.util.full_disk import storage_error
from eqhand.errors import OutputError

__all__ = ["LOCK_NAME", "FolderBusy", "hold_folder", "holder_of", "command_line"]

LOCK_NAME = ".eqhand-lock"

#: Folders this process holds: resolved path -> (pid, depth). The pid tells a forked child apart.
_HELD: dict[str, tuple[int, int]] = {}


class FolderBusy(OutputError):
    """Another live process holds the output folder."""


def command_line() -> str:
    """This process's command line as a user typed it (``eqhand train ...``), at most 300 characters."""
    prog = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "python"
    if prog in ("cli.py", "__main__.py", "-c", "-m", "commands.py", "python", "pytest"):
        prog = "eqhand" if prog != "pytest" else prog
    text = shlex.join([prog, *sys.argv[1:]])
    return text if len(text) <= 300 else text[:297] + "..."


def holder_of(folder: str | os.PathLike) -> dict[str, Any] | None:
    """What the lock file of ``folder`` says about its holder (``pid``, ``command``, ``started``), or
    ``None`` when there is no readable one. It says nothing about whether that holder still runs."""
    try:
        data = json.loads((Path(folder) / LOCK_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _alive(pid: Any) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _describe(info: dict[str, Any] | None) -> str:
    if not info:
        return "another process (its lock file says nothing more)"
    when = f", since {info['started']}" if info.get("started") else ""
    host = f" on {info['host']}" if info.get("host") and info.get("host") != socket.gethostname() else ""
    return f"pid {info.get('pid', '?')}{host} (`{info.get('command', '?')}`{when})"


def _raise_storage_error(exc: OSError, path: Path) -> None:
    """A full disk or a read-only file system: its own one-line message (:mod:`eqcheck.util.full_disk`)."""
    full = storage_error(exc, path)
    if full is not None:
        raise full from None


def _make_folder(folder: Path, option: str) -> Path | None:
    """Create ``folder`` (and missing parents); the topmost folder created, or ``None`` if it existed."""
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{option} {folder} is a file", expected="a folder for the outputs (new or existing)",
                          fix=f"choose another {option}")
    top = None
    for p in [folder, *folder.parents]:
        if p.exists():
            break
        top = p
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _raise_storage_error(exc, folder)
        raise OutputError(f"{option} {folder}: cannot write there ({exc.strerror or exc})",
                          expected="a folder this user can create files in",
                          fix=f"choose another {option} (or fix its permissions / attributes)") from None
    return top


def _open_locked(path: Path, folder: Path, option: str) -> int | None:
    """The fd of ``path`` holding the exclusive lock; ``None`` where the file system has no locks."""
    for _ in range(20):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            _raise_storage_error(exc, path)
            raise OutputError(f"{option} {folder}: cannot write there ({exc.strerror or exc})",
                              expected="a folder this user can create files in",
                              fix=f"choose another {option} (or fix its permissions / attributes)") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise FolderBusy(f"{option} {folder} is in use by another eqhand process: {_describe(holder_of(folder))}",
                             fix=f"wait for it to finish, or choose another {option}; nothing was changed") from None
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS):
                return None
            raise
        try:  # the file a releasing holder unlinked is not the lock any more: take the new one
            if os.fstat(fd).st_ino == os.stat(path).st_ino:
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)
    raise FolderBusy(f"{option} {folder}: its lock file keeps changing", fix="another process is starting and stopping "
                     "there; wait for it to finish, or choose another option")


def _markers(folder: Path) -> set[str]:
    return {p.name for p in folder.glob(".eqhand-*.json")}


def _clean_debris(folder: Path, before: set[str], created: Path | None) -> None:
    """After a failure: the new records that list nothing on disk, then the created folders left empty."""
    for name in _markers(folder) - before:
        try:
            listed = json.loads((folder / name).read_text(encoding="utf-8")).get("written", [])
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(listed, list) and not any(isinstance(n, str) and (folder / n).exists() for n in listed):
            (folder / name).unlink(missing_ok=True)
    if created is None:
        return
    for p in [folder, *folder.parents]:
        with contextlib.suppress(OSError):
            p.rmdir()  # only an empty folder goes
        if p == created or p.exists():
            break


@contextlib.contextmanager
def hold_folder(folder: str | os.PathLike, *, option: str = "--out", command: str | None = None,
                notice: Callable[[str], None] | None = None) -> Iterator[Path]:
    """Hold ``folder`` (created when missing) for the block; see the module docstring.

    **Arguments:** ``option``: how the command line names the folder (in messages); ``command``:
    the command recorded for other processes to read (default: this process's command line);
    ``notice``: told when a dead holder's lock is taken over (default: a line on stderr).
    """
    folder = Path(folder)
    key = os.path.realpath(folder)
    pid, depth = _HELD.get(key, (None, 0))
    if pid == os.getpid():
        _HELD[key] = (pid, depth + 1)
        try:
            yield folder
        finally:
            _HELD[key] = (pid, depth)
        return
    created = _make_folder(folder, option)
    path = folder / LOCK_NAME
    try:
        fd = _open_locked(path, folder, option)
    except BaseException:
        _clean_debris(folder, _markers(folder), created)
        raise
    before = _markers(folder)
    previous = holder_of(folder) if fd is not None else None
    if previous and previous.get("pid") != os.getpid():
        state = "is no longer running" if not _alive(previous.get("pid")) else "no longer holds it"
        (notice or (lambda t: print(f"eqhand: note: {t}", file=sys.stderr)))(
            f"took over the lock of {folder} from {_describe(previous)}, which {state}")
    if fd is not None:
        info = {"pid": os.getpid(), "command": command or command_line(), "host": socket.gethostname(),
                "started": time.strftime("%Y-%m-%d %H:%M:%S")}
        with contextlib.suppress(OSError):  # the lock is the flock; the text only names its holder (a full disk)
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
    _HELD[key] = (os.getpid(), 1)
    ok = False
    try:
        yield folder
        ok = True
    finally:
        _HELD.pop(key, None)
        if fd is not None:
            with contextlib.suppress(OSError):
                path.unlink()
            os.close(fd)
        if not ok:
            _clean_debris(folder, before, created)
