"""Shared test configuration: the ``pytester`` fixture tests the eqcheck plugin in a subprocess;
``mount_tmpfs`` gives the full-disk tests a small file system of their own."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

pytest_plugins = ["pytester"]


@pytest.fixture
def mount_tmpfs(tmp_path):
    """``mount_tmpfs("2m")``: a tmpfs of that size at ``tmp_path / "tiny"``, unmounted after the
    test; the test is skipped, with the reason, where mounting is not allowed (it needs root)."""
    mounted: list[Path] = []

    def mount(size: str) -> Path:
        mnt = tmp_path / "tiny"
        mnt.mkdir()
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)],
                              capture_output=True, text=True)
        if done.returncode:
            pytest.skip(f"cannot mount a {size} tmpfs here ({done.stderr.strip() or done.returncode}); the "
                        "full-disk tests need root and permission to mount")
        mounted.append(mnt)
        return mnt

    yield mount
    for mnt in mounted:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)
