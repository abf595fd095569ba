"""The house's layering is a contract (.importlinter, docs/ARCHITECTURE.md), and it can fail.

import-linter checks it on the real tree (no import cycle, no lower room importing a higher one,
eqcheck never importing eqhand, eqcheck's core rooms importing no escnn/emlp/jax/e3nn). The
negative control copies ``src/`` and adds one upward import (the EMLP layers importing the
command line): the same contracts must then be broken, naming that import.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(src: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(src)}
    return subprocess.run([str(LINT), "--no-cache", "--config", str(ROOT / ".importlinter")],
                          capture_output=True, text=True, env=env, cwd=cwd)


def test_the_layering_holds():
    run = _lint(ROOT / "src", ROOT)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert "0 broken" in run.stdout


def test_an_upward_import_breaks_the_contract(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT / "src", src, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    init = src / "eqhand" / "nn" / "__init__.py"
    init.write_text(init.read_text(encoding="utf-8") + "\nimport eqhand.apps.cli  # an upward import\n",
                    encoding="utf-8")
    run = _lint(src, tmp_path)
    assert run.returncode != 0, run.stdout[-4000:]
    assert "BROKEN" in run.stdout and "eqhand.nn" in run.stdout and "eqhand.apps" in run.stdout, run.stdout[-4000:]
