"""The error boundary (eqhand.errors.report_error): user errors exit 2 with one line, bugs exit 1."""

import errno

from eqhand.errors import UsageError, report_error


def _raised(exc, cause=None):
    try:
        try:
            if cause is not None:
                raise cause
        finally:
            raise exc
    except Exception as caught:  # noqa: BLE001 - the exception as a boundary receives it
        return caught


def test_a_full_disk_is_the_users_also_from_torchs_writer(capsys):
    torch_error = _raised(RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 952512 vs 952416"),
                          OSError(errno.ENOSPC, "No space left on device"))
    assert report_error("eqhand", torch_error, debug=False) == 2
    err = capsys.readouterr().err
    assert err.startswith("eqhand: error: no space left on ") and err.count("\n") == 1
    assert report_error("eqhand", OSError(errno.EROFS, "Read-only file system"), debug=False) == 2
    assert "read-only file system" in capsys.readouterr().err
    assert report_error("eqhand", OSError(errno.EDQUOT, "Disk quota exceeded"), debug=False) == 2
    assert "disk quota exceeded on" in capsys.readouterr().err


def test_user_errors_and_bugs(capsys):
    assert report_error("eqhand", UsageError("--x 3: out of range"), debug=False) == 2
    assert capsys.readouterr().err == "eqhand: error: --x 3: out of range\n"
    assert report_error("eqhand", RuntimeError("[enforce fail at inline_container.cc:1] other"), debug=False) == 1
    assert "internal error" in capsys.readouterr().err  # not every torch writer error is a full disk
