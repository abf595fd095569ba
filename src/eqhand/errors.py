"""The errors a user causes and can fix, apart from the bugs.

Every exception raised because of what the user gave (an argument, a file, a folder) derives from
:class:`EqhandError`; its message is one line naming what was expected, what was found and the
fix. The command line (:mod:`eqhand.apps.cli`) prints that line and exits with status 2; any other
exception is a bug in eqhand and exits with status 1 and a pointer to report it.

The identity the CLI keeps: ``exit status 2  <=>  isinstance(exc, EqhandError) or
is_environment_error(exc) or storage_error(exc)``, never "any ``ValueError``". A write the storage
refused (a full disk, a quota, a read-only file system, torch's writer failures among them;
:mod:`eqcheck.util.full_disk`) is the user's: "no space left on DEVICE writing FILE (needs about N
MB; M MB free)".

Subclasses also derive from the builtin type older callers caught (``ValueError``,
``FileExistsError``, ...), so ``except ValueError`` around a data loader keeps working.

**Which is which.** The test: could someone using ``eqhand`` (its command line, or its documented
API called with values of the documented types) cause it by what they chose? Then it is an
:class:`EqhandError`; otherwise a bare ``ValueError`` (or ``TypeError``), a bug in the caller.

* :class:`UsageError`: a value the user chose is out of range or names nothing: a CLI option, a
  ``--set KEY=VALUE``, a field of a config the user fills (``TrainConfig``, ``SynthConfig``, a model
  size's ``EqHandConfig`` / ``BaselineConfig``: layer counts, widths, pooling names, image size),
  the arguments of a stage's or a baseline's constructor that come from those configs, a camera's
  size and field of view, a hand's shape factors, a pose, finger or joint name, a template's vertex
  count, a joint regressor that does not fit the checkpoint's mesh, the comparison's runs folder
  holding another configuration's run. :class:`eqhand.data.errors.DataError`: a dataset on disk
  (files, sizes, indices, an empty split). :class:`OutputError`, :class:`ResourceLimitError`,
  :class:`eqhand.checkpoint.CheckpointError`: outputs, limits and checkpoint files.
* ``ValueError`` stays for programming errors: a tensor of the wrong shape, rank or type handed
  between eqhand's own functions (a forward pass's input, a ``GeometricTensor`` of another field
  type, faces not ``(F, 3)``, a Laplacian of another size, handedness flags for another batch), a
  module in training mode where eval mode is required, an EMLP layer's internal arguments
  (:mod:`eqhand.nn`). These cannot come from the command line, whose inputs are validated first.

One translation is deliberate: ``eqhand train`` builds the model from the user's configuration,
so whatever the constructor (or the torch / escnn layers under it) refuses with a ``ValueError`` or
``TypeError`` is reported as a :class:`UsageError` naming the setting (:mod:`eqhand.train`).
"""

from __future__ import annotations

import errno
import sys

__all__ = [
    "EqhandError",
    "UsageError",
    "OutputError",
    "OutputExistsError",
    "ResourceLimitError",
    "one_line",
    "describe_environment_error",
    "is_environment_error",
    "report_error",
]


class EqhandError(Exception):
    """A failure the user caused and can fix. ``str(exc)``: expected / found / fix, one line.

    ``EqhandError(message)`` or ``EqhandError(what, expected=..., found=..., fix=...)``.
    """

    def __init__(self, message: str, *, expected: str | None = None, found: str | None = None,
                 fix: str | None = None) -> None:
        parts = [message]
        if expected is not None:
            parts.append(f"expected {expected}")
        if found is not None:
            parts.append(f"found {found}")
        if fix is not None:
            parts.append(fix)
        super().__init__("; ".join(parts))


class UsageError(EqhandError, ValueError):
    """An argument value is out of range, of the wrong type or names nothing that exists."""


class OutputError(EqhandError, OSError):
    """An output path cannot be written: not a folder, not writable, or holding files eqhand did not write."""


class OutputExistsError(OutputError, FileExistsError):
    """An output already holds results and the command was not asked to replace them."""


class ResourceLimitError(EqhandError, ValueError):
    """An input is larger than the limit the command works within (e.g. ``--max-pixels``)."""


#: errno values that describe the user's environment (a path, its permissions, the disk), not a bug.
_ENVIRONMENT_ERRNOS = {errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT, errno.ENOENT,
                       errno.ENOTDIR, errno.EISDIR, errno.EEXIST, errno.ENAMETOOLONG, errno.ELOOP,
                       errno.ENOTEMPTY, errno.EMFILE}


def is_environment_error(exc: BaseException) -> bool:
    """A missing / existing / protected path, or an ``OSError`` about a named path caused by the environment (permissions, a full disk,
    a missing folder), which the user fixes, as opposed to one from a bug."""
    if isinstance(exc, (FileNotFoundError, FileExistsError, NotADirectoryError, IsADirectoryError, PermissionError)):
        return True  # these name a path the user gave or must fix, with or without ``filename``
    return isinstance(exc, OSError) and exc.errno in _ENVIRONMENT_ERRNOS and exc.filename is not None


_FIXES = {
    errno.EACCES: "make it writable or choose another path",
    errno.EPERM: "the file or folder is protected (e.g. chattr +i); choose another path",
    errno.EROFS: "the file system is read-only; choose another path",
    errno.ENOSPC: "the disk is full; free space or choose another path",
    errno.EDQUOT: "the disk quota is exceeded; free space or choose another path",
    errno.ENOENT: "check the path",
    errno.ENOTDIR: "a part of the path is a file, not a folder; choose another path",
    errno.EISDIR: "it is a folder; give a file",
    errno.EEXIST: "remove it or choose another path",
}


def describe_environment_error(exc: OSError) -> str:
    """One line for an environment ``OSError``: the path, what went wrong, the fix."""
    path = exc.filename if exc.filename2 is None else f"{exc.filename} -> {exc.filename2}"
    fix = _FIXES.get(exc.errno, "check the path and its permissions")
    return f"cannot use {path}: {exc.strerror or type(exc).__name__}; {fix}"


def one_line(text: str) -> str:
    """``text`` with its lines joined by `` | `` (a multi-line message printed as one line)."""
    return " | ".join(line.strip() for line in str(text).splitlines() if line.strip())


def report_error(prog: str, exc: BaseException, debug: bool) -> int:
    """The one error boundary: print one line for ``exc`` and return the exit status (2 user, 1 bug).

    Re-raises under ``debug`` (the traceback is shown) for a bug.
    """
    from eqcheck.util.full_disk import storage_error

    if isinstance(exc, EqhandError):
        print(f"{prog}: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    full = storage_error(exc)  # before the generic OSError text: the device, the file, the space
    if full is not None:
        print(f"{prog}: error: {one_line(str(full))}", file=sys.stderr)
        return 2
    if is_environment_error(exc):
        msg = describe_environment_error(exc) if exc.filename is not None else str(exc)  # type: ignore[attr-defined]
        print(f"{prog}: error: {one_line(msg)}", file=sys.stderr)
        return 2
    if debug:
        raise exc
    text = one_line(str(exc))[:300] or "(no message)"
    print(f"{prog}: internal error (a bug, please report it with the command line): {type(exc).__name__}: {text}; "
          f"rerun with `{prog} --debug ...` for the traceback", file=sys.stderr)
    return 1
