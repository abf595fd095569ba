"""The tolerance policy: dtype-scaled for exact elements, loose for approximate ones, always explained."""

from __future__ import annotations

import math

import pytest
import torch

from eqcheck import InvalidArgument, Tolerance, machine_epsilon, tolerance_for
from eqcheck.check.tolerance import APPROXIMATE, EXACT, dtype_name

# eqcheck's own unit tests: their deliberately broken functions are no claim about the project.
pytestmark = pytest.mark.eqcheck_no_record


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


def test_approximate_tolerance_follows_the_interpolation_floor_of_the_data():
    from eqcheck.check.tolerance import INTERPOLATION_FACTOR

    low = tolerance_for("float32", False, interpolation_floor=0.01)
    assert low.rtol == APPROXIMATE["float32"][1]  # never stricter than the default
    high = tolerance_for("float32", False, interpolation_floor=0.8)
    assert high.rtol == pytest.approx(INTERPOLATION_FACTOR * 0.8)
    assert "round-trip interpolation error on these data is 0.8" in high.why
    assert tolerance_for("float32", False, rtol=0.1, interpolation_floor=0.8).rtol == 0.1  # user's wins


def test_check_uses_the_floor_so_noise_does_not_fail_a_correct_network():
    from controls import escnn_c8_stack
    from eqcheck import check_equivariance

    net = escnn_c8_stack(fields=2, size=17)
    noise = torch.rand(2, 1, 17, 17, generator=torch.Generator().manual_seed(0))
    r = check_equivariance(net, noise)
    assert r.passed, [(e.label, e.rel_norm, e.tolerance.rtol) for e in r.elements]
    assert all("round-trip" in e.tolerance.why for e in r.approximate_elements)
    # The floor is measured, not assumed: noise interpolates far worse than a smooth image.
    assert max(e.tolerance.rtol for e in r.approximate_elements) > APPROXIMATE["float32"][1]


def test_defaults_have_no_absolute_floor_and_say_the_zero_rule():
    for dtype in ("float32", "float64"):
        for exact in (True, False):
            t = tolerance_for(dtype, exact)
            assert t.atol == 0.0
            assert "no absolute floor" in t.why and "exactly zero field must match exactly" in t.why
            assert t.bound(1e-9) == pytest.approx(t.bound(1.0) * 1e-9)  # scales with the output
    assert "absolute floor in output units" in tolerance_for("float32", True, atol=1e-6).why
