"""docs/WHICH_ACTIONS.md: every example runs, and prints what the page shows, where it is stable.

What is compared, check by check (in the order printed):

* the verdict line (``equivariance check '<name>': PASSED``): name and status, always;
* the ``worst:`` line of a **failed** check: the element's label, whether it is exact, and the output
  index. A failure is structural, so its worst element does not depend on rounding;
* the ``worst:`` line of a **passed** check: only that it is exact or approximate as shown and within
  its tolerance. Which element and index come out worst among rounding-level errors depends on the
  last digits of the arithmetic (another CPU, another BLAS), so they are not compared;
* the ``(N exact elements)`` counts and every other line that holds no measured float.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "WHICH_ACTIONS.md"
BLOCKS = re.findall(r"```python\n(.*?)```\n\n```\n(.*?)```", DOC.read_text(), re.S)
VERDICT = re.compile(r"^equivariance check '([^']*)': (PASSED|FAILED|UNTESTED|ERROR)(.*)$", re.M)
WORST = re.compile(r"^  worst: (.*) \((exact|approximate) element\) at output index (\[[^\]]*\]): \S+ \S+ = (\S+)x what")
FLOAT = re.compile(r"\d\.\d|\de[-+]")


def checks(text: str) -> list[dict]:
    """The checks printed in ``text``: verdict, the rest of the verdict line, the worst line's parts,
    and the other lines without measured floats."""
    out: list[dict] = []
    for line in text.splitlines():
        v = VERDICT.match(line)
        if v:
            out.append({"name": v[1], "status": v[2], "tail": v[3], "worst": None, "lines": []})
            continue
        if not out or line.startswith("[Memory]"):
            continue
        w = WORST.match(line)
        if w:
            out[-1]["worst"] = {"label": w[1], "exact": w[2], "index": w[3], "ratio": float(w[4])}
        elif not FLOAT.search(line):
            out[-1]["lines"].append(line.strip())
    return out


def stable(c: dict) -> dict:
    """What a rerun must reproduce of one check (see the module docstring)."""
    w = c["worst"]
    if w is not None:
        w = dict(w) if c["status"] == "FAILED" else {"exact": w["exact"], "within": w["ratio"] <= 1.0}
        w.pop("ratio", None)
    return {"name": c["name"], "status": c["status"], "tail": c["tail"], "worst": w, "lines": c["lines"]}


def test_the_page_has_the_five_families_declare_and_a_zoo():
    text = DOC.read_text()
    assert len(BLOCKS) == 6
    for word in ("e3nn", "escnn", "emlp", "EGNN-style", "PyG-style", "Your own layers"):
        assert f"## {word}" in text
    assert "<!-- zoo-table:e3nn -->" in text and "<!-- zoo-table:escnn -->" in text


def test_the_comparison_ignores_rounding_and_not_verdicts():
    shown = ("equivariance check 'm': PASSED\n  worst: A (exact element) at output index [1, 2]: rel_max 1e-07 = 0.001x "
             "what the tolerance allows\nequivariance check 'n': FAILED\n  worst: B (exact element) at output index "
             "[0]: rel_max 2 = 2e+04x what the tolerance allows")
    other_rounding = shown.replace("A (exact", "C (exact").replace("[1, 2]", "[3, 3]").replace("1e-07", "2e-07")
    assert [stable(c) for c in checks(shown)] == [stable(c) for c in checks(other_rounding)]
    for changed in (shown.replace("B (exact", "D (exact"), shown.replace("'n': FAILED", "'n': PASSED"),
                    shown.replace("[0]:", "[1]:"), shown.replace("0.001x", "2x")):
        assert [stable(c) for c in checks(shown)] != [stable(c) for c in checks(changed)]


@pytest.mark.slow
@pytest.mark.parametrize("code, shown", BLOCKS, ids=["e3nn", "escnn", "emlp", "egnn", "pyg", "declare"])
def test_example_runs_and_prints_what_the_page_shows(code, shown):
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    ours, theirs = checks(run.stdout), checks(shown)
    assert ours and len(ours) == len(theirs)
    assert [stable(c) for c in ours] == [stable(c) for c in theirs]
