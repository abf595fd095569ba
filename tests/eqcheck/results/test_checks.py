"""The records of a check (eqcheck.results.checks): what counts as evidence, and a JSON round trip
that loses nothing, NaN and infinities included (strict JSON, docs/RESULTS_SCHEMA.md)."""

from __future__ import annotations

import json
import math

import torch

from eqcheck import C, ImageRotation, check_equivariance
from eqcheck.results.checks import CheckResult, ElementRecord
from eqcheck.results.figures import verdict
from eqcheck.results.jsonnum import num_from_json, num_to_json

X = torch.randn(2, 1, 9, 9, generator=torch.Generator().manual_seed(0))
ACT = ImageRotation(C(4))


def test_only_judged_non_degenerate_elements_are_evidence():
    assert ElementRecord(label="g", radians=0.5, exact=True, status="passed").informative
    assert ElementRecord(label="g", radians=0.5, exact=True, status="failed").informative
    assert not ElementRecord(label="e", radians=0.0, exact=True, status="passed", degenerate=True).informative
    assert not ElementRecord(label="g", radians=0.5, exact=True, status="untested").informative


def test_a_result_survives_its_json_round_trip():
    r = check_equivariance(lambda t: 2 * t, X, ACT, ACT, elements=[0, 1, 3])
    back = CheckResult.from_json(r.to_json_string())
    assert back.to_json() == r.to_json()
    assert (back.status, back.informative, len(back.elements)) == ("passed", 2, 3)
    assert [e.degenerate for e in back.elements] == [True, False, False]


def test_a_broken_model_round_trips_as_failed_with_its_worst_element():
    r = check_equivariance(lambda t: t + torch.arange(81.0).reshape(9, 9), X, ACT, ACT, elements=[1], expected="failed")
    back = CheckResult.from_json(json.loads(r.to_json_string()))
    assert back.status == "failed" and back.worst.label == r.worst.label


def test_non_finite_numbers_are_strict_json():
    for x in (float("nan"), float("inf"), float("-inf"), 1.5, None):
        text = json.dumps(num_to_json(x), allow_nan=False)  # raises if a NaN slipped through
        y = num_from_json(json.loads(text))
        # exact by construction: JSON writes the shortest repr that reads back to the same float
        assert (y is None and x is None) or (math.isnan(x) and math.isnan(y)) or y == x


def test_the_verdict_is_the_ratio_to_the_bound():
    assert verdict(1.0) == "passed" and verdict(0.0) == "passed"
    assert verdict(1.0000001) == "failed" and verdict(None) == "failed"
