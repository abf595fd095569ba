"""Refinement verdicts: a falling error passes with its slope, a plateau fails with its floor,
one level is the labelled fallback, and bad ladders are refused with the fix."""

from __future__ import annotations

import pytest

from eqcheck.errors import InvalidArgument
from eqcheck.refinement import FALLBACK_BOUND, refine, refinement_verdict, single_level_verdict


def test_discretisation_error_passes_with_its_slope():
    v = refinement_verdict([0.05, 0.2, 0.1], [0.0024, 0.04, 0.01])  # any order; slope 2
    assert v.status == "passed" and v.floor is None and not v.fallback
    assert v.slope == pytest.approx(2.0, abs=0.05) and v.levels == [0.2, 0.1, 0.05]
    assert "falls" in v.reason


def test_plateau_fails_with_its_floor():
    v = refinement_verdict([0.2, 0.1, 0.05], [1.41, 1.41, 1.35])
    assert v.status == "failed" and v.floor == pytest.approx(1.35) and abs(v.slope) < 0.1
    # falling at first, then a floor: the finest step decides
    w = refinement_verdict([0.4, 0.2, 0.1, 0.05], [0.4, 0.1, 0.05, 0.049])
    assert w.status == "failed" and w.slope > 0.5 and w.finest_slope < 0.1


def test_single_level_is_a_labelled_fallback():
    v = single_level_verdict(0.3)
    assert v.passed and v.fallback and "FALLBACK" in v.reason and v.slope is None
    assert not single_level_verdict(FALLBACK_BOUND * 1.1).passed
    assert refine(lambda s: 0.3, [0.1]).fallback


def test_refine_measures_each_step():
    seen = []
    v = refine(lambda s: seen.append(s) or s["h"] ** 1.5, [{"h": 0.2}, {"h": 0.1}, {"h": 0.05}], level_of=lambda s: s["h"])
    assert len(seen) == 3 and v.passed and v.slope == pytest.approx(1.5)
    assert v.to_json()["status"] == "passed"


@pytest.mark.parametrize("levels, errors, match", [
    ([0.1], [0.1], "at least two distinct levels"),
    ([0.1, 0.1], [0.1, 0.2], "at least two distinct levels"),
    ([0.1, 0.2], [0.1], "differ in length"),
    ([0.1, -0.2], [0.1, 0.2], "positive"),
])
def test_bad_ladders(levels, errors, match):
    with pytest.raises(InvalidArgument, match=match):
        refinement_verdict(levels, errors)
    with pytest.raises(InvalidArgument, match="empty"):
        refine(lambda s: 0.0, [])
