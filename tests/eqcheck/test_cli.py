"""The ``eqcheck`` command line's error boundary: one line on stderr, exit 2 for what the user can
fix (a missing extra, an unreadable or too-deep JSON, a full disk, a quota, a read-only file
system), 1 for a bug; nothing half-written and no folder left behind (issues 19 and 21)."""

from __future__ import annotations

import errno
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from eqcheck.cli import main
from eqcheck.report.schema import MAX_DEPTH, SCHEMA_ID

pytestmark = pytest.mark.eqcheck_no_record

GOOD = {"schema": SCHEMA_ID, "checks": [{"name": "enc", "status": "passed", "group": "C8"}]}


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err, err
    return lines[0]


def _write(path: Path, value) -> Path:
    path.write_text(json.dumps(value) if not isinstance(value, str) else value, encoding="utf-8")
    return path


def test_a_100000_deep_json_is_one_line_and_writes_nothing(tmp_path, capsys):
    deep = _write(tmp_path / "deep.json", "[" * 100_000 + "]" * 100_000)
    out = tmp_path / "out"
    assert main(["report", "--results", str(deep), "--out", str(out)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"eqcheck report: {deep}: arrays and objects nested more than {MAX_DEPTH} levels deep")
    assert not out.exists()


def test_a_json_deeper_than_the_limit_but_within_python_s_is_refused_too(tmp_path, capsys):
    """200 levels parse (json's own limit is near 1000), inside a key the schema does not know."""
    doc = dict(GOOD, extra=json.loads("[" * 200 + "]" * 200))
    assert main(["report", "--results", str(_write(tmp_path / "r.json", doc)), "--out", str(tmp_path / "o")]) == 2
    assert "nested more than 64 levels deep" in _one_line(capsys.readouterr().err)
    shallow = dict(GOOD, extra=json.loads("[" * 40 + "]" * 40))  # the negative control: a deep but fair file
    assert main(["report", "--results", str(_write(tmp_path / "s.json", shallow)), "--out", str(tmp_path / "o")]) == 0


def test_a_folder_or_binary_file_as_results(tmp_path, capsys):
    assert main(["report", "--results", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "found a folder" in _one_line(capsys.readouterr().err)
    (tmp_path / "b.json").write_bytes(b"\xff\xfe\x00\x81")
    assert main(["report", "--results", str(tmp_path / "b.json"), "--out", str(tmp_path / "o")]) == 2
    assert "is not a results JSON (not UTF-8 text)" in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


def test_a_missing_extra_names_the_eqcheck_extra(tmp_path):
    """A fresh interpreter in which matplotlib cannot be imported (the eqcheck core install)."""
    results = _write(tmp_path / "r.json", GOOD)
    probe = textwrap.dedent(f"""
        import sys
        sys.modules["matplotlib"] = None  # import matplotlib -> ModuleNotFoundError, as when not installed
        from eqcheck.cli import main
        sys.exit(main(["report", "--results", {str(results)!r}, "--out", {str(tmp_path / "o")!r}]))
    """)
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr
    assert _one_line(done.stderr) == ("eqcheck report: this command needs matplotlib, which is not installed; "
                                      "install eqcheck's 'report' extra: pip install 'eqcheck[report]'")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("num, start", [
    (errno.ENOSPC, "no space left on "),
    (errno.EDQUOT, "disk quota exceeded on "),
    (errno.EROFS, "read-only file system "),
])
def test_storage_refusals_are_one_line_exit_2_and_leave_no_folder(tmp_path, capsys, monkeypatch, num, start):
    """The write of index.html raising what the storage raises (simulated: this works for every
    errno on any machine; the real tmpfs is below)."""
    from eqcheck.report import page

    def refuse(path, text):
        raise OSError(num, __import__("os").strerror(num), str(path))

    monkeypatch.setattr(page, "atomic_write_text", refuse)
    out = tmp_path / "new" / "deeper"
    assert main(["report", "--results", str(_write(tmp_path / "r.json", GOOD)), "--out", str(out)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"eqcheck report: {start}"), line
    assert str(out / "index.html") in line
    assert not (tmp_path / "new").exists()  # the folders this command created are gone again


@pytest.fixture
def tiny_disk(mount_tmpfs):
    return mount_tmpfs("64k")


def test_a_real_full_disk_keeps_the_old_page(tiny_disk, tmp_path, capsys):
    from eqcheck.report import render

    small = render({"schema": SCHEMA_ID}, tiny_disk / "rep")  # fits: the minimal page is ~30 KB
    before = small.read_bytes()
    big = dict(GOOD, checks=[dict(GOOD["checks"][0], name=f"check {i} " + "x" * 200) for i in range(400)])
    assert main(["report", "--results", str(_write(tmp_path / "big.json", big)), "--out", str(tiny_disk / "rep")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"eqcheck report: no space left on {tiny_disk} (tmpfs) writing {small} (needs about "), line
    assert line.endswith("free); free space there or choose another output folder")
    assert small.read_bytes() == before and [p.name for p in small.parent.iterdir()] == ["index.html"]


def test_a_bug_is_an_internal_error_line_and_exit_1(tmp_path, capsys, monkeypatch):
    from eqcheck.report import page

    def broken(results, out_dir):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(page, "render", broken)
    monkeypatch.setattr("eqcheck.report.render", broken)
    args = ["report", "--results", str(_write(tmp_path / "r.json", GOOD)), "--out", str(tmp_path / "o")]
    monkeypatch.delenv("EQCHECK_DEBUG", raising=False)
    assert main(args) == 1
    assert _one_line(capsys.readouterr().err) == (
        "eqcheck report: internal error (a bug, please report it with the command line): RuntimeError: boom | "
        "second line; rerun with EQCHECK_DEBUG=1 for the traceback")
    monkeypatch.setenv("EQCHECK_DEBUG", "1")
    with pytest.raises(RuntimeError, match="boom"):
        main(args)


def test_the_good_path_still_writes_the_page(tmp_path, capsys):
    out = tmp_path / "a" / "b"
    assert main(["report", "--results", str(_write(tmp_path / "r.json", GOOD)), "--out", str(out)]) == 0
    assert (out / "index.html").is_file() and "wrote" in capsys.readouterr().out
