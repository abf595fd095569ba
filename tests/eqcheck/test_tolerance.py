"""The tolerance policy: dtype-scaled for exact elements, loose for approximate ones, always explained."""

from __future__ import annotations

import math

import pytest
import torch

from eqcheck import InvalidArgument, Tolerance, machine_epsilon, tolerance_for
from eqcheck.tolerance import APPROXIMATE, EXACT, dtype_name


def test_machine_epsilon_and_dtype_names():
    assert machine_epsilon(torch.float32) == 2.0**-23 == torch.finfo(torch.float32).eps
    assert machine_epsilon("float64") == torch.finfo(torch.float64).eps
    assert dtype_name(torch.float64) == "float64" and dtype_name("double") == "float64"
    with pytest.raises(InvalidArgument, match="floating-point dtype"):
        machine_epsilon(torch.int64)


def test_exact_tolerances_scale_with_the_dtype_and_say_why():
    t32, t64 = tolerance_for("float32", True), tolerance_for(torch.float64, True)
    assert t64.rtol < t32.rtol * 1e-4
    for t, name in ((t32, "float32"), (t64, "float64")):
        assert t.metric == "max"
        assert t.why.startswith(f"{name}, exact element")
        assert "rounding only" in t.why and "default" in t.why
        assert 100 < t.rtol / machine_epsilon(name) < 1e6  # a multiple of eps, not an arbitrary number
    assert f"about {t32.rtol / 2**-23:.0f} eps" in t32.why


def test_approximate_elements_get_a_loose_norm_tolerance():
    t = tolerance_for("float32", False, how="C8[1] (45°) interpolates on the input")
    assert t.metric == "norm" and t.rtol == APPROXIMATE["float32"][1]
    assert t.rtol > 1000 * EXACT["float32"][1]
    assert "approximate element (C8[1] (45°) interpolates on the input)" in t.why
    assert "gross breakage" in t.why


def test_overrides_are_named():
    t = tolerance_for("float32", True, rtol=1e-3)
    assert t.rtol == 1e-3 and t.atol == EXACT["float32"][0]
    assert "user override of rtol" in t.why
    t = tolerance_for("float32", False, atol=0.0, rtol=0.05)
    assert "user override of atol and rtol" in t.why


def test_upcast_modules_keep_the_tolerance_of_their_parameters():
    t = tolerance_for("float64", True, built_in=torch.float32)
    assert t.rtol == EXACT["float32"][1]
    assert "built in float32" in t.why
    assert tolerance_for("float64", True, built_in=torch.float64).rtol == EXACT["float64"][1]
    assert tolerance_for("float32", True, built_in=torch.float64).rtol == EXACT["float32"][1]  # downcast: own dtype


def test_bounds_and_validation():
    t = Tolerance(atol=1e-3, rtol=0.1, why="test")
    assert t.bound(2.0) == pytest.approx(0.201)
    n = Tolerance(atol=1e-3, rtol=0.1, why="test", metric="norm")
    assert n.bound(2.0, n=100) == pytest.approx(1e-2 + 0.2)
    with pytest.raises(InvalidArgument, match="atol must be >= 0"):
        Tolerance(atol=-1.0, rtol=0.1, why="")
    with pytest.raises(InvalidArgument, match="rtol must be finite"):
        Tolerance(atol=0.0, rtol=math.inf, why="")
    with pytest.raises(InvalidArgument, match="metric"):
        Tolerance(atol=0.0, rtol=0.1, why="", metric="rms")
    assert Tolerance.from_json(n.to_json()) == n
