"""docs/WHICH_ACTIONS.md: every example runs, and prints the verdicts the page shows."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "WHICH_ACTIONS.md"
BLOCKS = re.findall(r"```python\n(.*?)```\n\n```\n(.*?)```", DOC.read_text(), re.S)
VERDICT = re.compile(r"^equivariance check '([^']*)': (PASSED|FAILED|UNTESTED)", re.M)


def test_the_page_has_the_five_families():
    assert len(BLOCKS) == 5
    for word in ("e3nn", "escnn", "emlp", "EGNN-style", "PyG-style"):
        assert f"## {word}" in DOC.read_text()


@pytest.mark.slow
@pytest.mark.parametrize("code, shown", BLOCKS, ids=["e3nn", "escnn", "emlp", "egnn", "pyg"])
def test_example_runs_and_gives_the_shown_verdicts(code, shown):
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    assert VERDICT.findall(run.stdout) == VERDICT.findall(shown)
