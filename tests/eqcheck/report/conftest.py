"""Shared fixtures of the report tests: the sample results and the page rendered from them once."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

FIXTURES = Path(__file__).parent / "fixtures"
SAMPLE = FIXTURES / "results_sample.json"
XSS = "<img src=x onerror=alert(1)>"
RANK = {"passed": 0, "untested": 1, "failed": 2, "error": 3}


def expected_figure_count(results: dict) -> int:
    """Figures the page must show, counted from the results (not from the renderer)."""
    # one curve figure per stage and kind of inputs (curves on other inputs never share an axis)
    stages = {(c.get("stage") or "unnamed stage", c.get("inputs") or None) for c in results.get("curves") or []}
    training_curves = bool((results.get("training") or {}).get("curves"))
    return (len(stages) + len(results.get("traces") or []) + bool(results.get("lie"))
            + len(results.get("meshes") or []) + training_curves)


@pytest.fixture(scope="session")
def sample_results() -> dict:
    return json.loads(SAMPLE.read_text(encoding="utf-8"))


@pytest.fixture(scope="session")
def rendered_sample(tmp_path_factory, sample_results) -> Path:
    from eqcheck.report import render

    return render(sample_results, tmp_path_factory.mktemp("report"))
