"""check_equivariance (measure), assert_equivariant (assert), format_result (format)."""

from __future__ import annotations

import json
import math

import pytest
import torch
from torch import nn

from eqcheck import (
    SO2,
    C,
    CheckResult,
    ImageRotation,
    InvalidArgument,
    RepAction,
    ShapeMismatch,
    Trivial,
    assert_equivariant,
    check_equivariance,
    format_result,
    irrep,
)
from eqcheck.check import default_elements, measure_error, module_mode
from eqcheck.results.figures import verdict
from eqcheck.check.tolerance import tolerance_for

# eqcheck's own unit tests: their deliberately broken functions are no claim about the project.
pytestmark = pytest.mark.eqcheck_no_record

ROT4 = ImageRotation(C(4))
ROT8 = ImageRotation(C(8))


def _img(b=2, c=1, s=9, seed=0, dtype=torch.float32):
    return torch.rand(b, c, s, s, generator=torch.Generator().manual_seed(seed), dtype=dtype)


def _symmetric_conv(dtype=torch.float32) -> nn.Conv2d:
    """A 3x3 conv whose kernel is invariant under 90-degree rotations: equivariant for C4 up to
    the rounding of a different summation order."""
    conv = nn.Conv2d(1, 1, 3, padding=1, bias=False).to(dtype)
    k = torch.tensor([[1.0, 2.0, 1.0], [2.0, 4.0, 2.0], [1.0, 2.0, 1.0]], dtype=dtype) / 7.3
    with torch.no_grad():
        conv.weight.copy_(k[None, None])
    return conv


# ------------------------------------------------------------------------------ measuring
def test_measure_error_definitions():
    b = torch.tensor([[1.0, -2.0, 0.0, 4.0]])
    a = b + torch.tensor([[0.0, 0.5, 0.0, -1.0]])
    tol = tolerance_for("float32", True)
    m = measure_error(a, b, "float32", tol)
    assert m.abs_max == pytest.approx(1.0)
    assert m.abs_mean == pytest.approx(1.5 / 4)
    assert m.rel_max == pytest.approx(1.0 / 4.0)  # against max|b|, not entry by entry
    assert m.rel_mean == pytest.approx((1.5 / 4) / (7.0 / 4))
    assert m.rel_norm == pytest.approx(math.sqrt(1.25) / math.sqrt(21.0))
    assert m.worst_index == [0, 3]
    assert m.eps_units == pytest.approx(0.25 / 2**-23)
    assert m.ratio > 1 and verdict(m.ratio) == "failed"  # judged apart from measuring
    assert not hasattr(m, "passed")


def test_measure_error_tuple_outputs_prefix_the_part():
    tol = tolerance_for("float64", True)
    a = (torch.zeros(2, 3), torch.ones(4))
    b = (torch.zeros(2, 3), torch.tensor([1.0, 1.0, 3.0, 1.0]))
    m = measure_error(a, b, "float64", tol)
    assert m.worst_index == [1, 2]
    assert m.rel_max == pytest.approx(2 / 3)


def test_equivariant_function_passes_at_every_c4_element():
    r = check_equivariance(lambda x: x**2 + 1, _img(), ROT4, ROT4)
    assert r.status == "passed"
    assert [e.label for e in r.elements] == [g.label for g in C(4).elements()]
    assert all(e.exact for e in r.elements)
    assert all(e.abs_max == 0 for e in r.elements)


def test_rounding_level_error_passes_and_is_counted_in_eps():
    r = check_equivariance(_symmetric_conv(), _img(s=17), ROT4, ROT4)
    assert r.passed
    worst = max(r.elements, key=lambda e: e.rel_max)
    assert 0 < worst.rel_max < 1e-5
    assert worst.eps_units == pytest.approx(worst.rel_max / 2**-23)


def test_exact_and_approximate_elements_are_kept_apart():
    r = check_equivariance(lambda x: 2 * x, _img(s=9), ROT8, ROT8)
    assert [e.exact for e in r.elements] == [True, False, True, False, True, False, True, False]
    ex, ap = r.summary(True), r.summary(False)
    assert ex["count"] == 4 and ap["count"] == 4
    assert ex["rel_max"] == 0  # pixel permutations commute with 2x exactly
    assert ap["rel_max"] == 0  # and so do interpolations (linear, pointwise)
    assert r.exact_elements[0].tolerance.metric == "max"
    assert r.approximate_elements[0].tolerance.metric == "norm"
    assert "approximate" in r.approximate_elements[0].tolerance.why


def test_approximate_failure_does_not_hide_behind_exact_pass():
    # Zeroing a square frame commutes with 90-degree turns (exact) but not with 45-degree ones.
    def frame(x):
        y = x.clone()
        y[..., :2, :] = 0
        y[..., -2:, :] = 0
        y[..., :, :2] = 0
        y[..., :, -2:] = 0
        return y

    r = check_equivariance(frame, _img(s=9), ROT8, ROT8, approx_rtol=0.05)
    assert r.status == "failed"
    assert all(e.passed for e in r.exact_elements)
    assert not any(e.passed for e in r.approximate_elements)
    assert r.worst.exact is False
    assert "only approximate (interpolated) elements fail" in format_result(r)
    assert "user override of rtol" in r.approximate_elements[0].tolerance.why


def test_invariance_is_the_trivial_output_action():
    r = check_equivariance(lambda x: x.sum(dim=(-1, -2)), _img(), ROT4, Trivial(C(4)))
    assert r.passed
    r = check_equivariance(lambda x: x[..., 0, :].sum(-1), _img(), ROT4, Trivial(C(4)))
    assert r.status == "failed"


def test_so2_default_elements_are_special_plus_seeded_haar_samples():
    els = default_elements(SO2(), n_samples=5, seed=3)
    assert [round(g.degrees) for g in els[:4]] == [0, 90, 180, 270]
    assert len(els) == 9
    assert els == default_elements(SO2(), n_samples=5, seed=3)
    assert els != default_elements(SO2(), n_samples=5, seed=4)
    act = RepAction(irrep(SO2(), 1))
    r = check_equivariance(lambda v: 3 * v, torch.randn(4, 2, dtype=torch.float64), act, act, n_samples=5, seed=3)
    assert r.passed and len(r.elements) == 9 and r.seed == 3


def test_integer_elements_name_indices_and_bad_ones_are_rejected():
    r = check_equivariance(lambda x: x, _img(), ROT8, ROT8, elements=[2, 6])
    assert [e.label for e in r.elements] == ["C8[2] (90°)", "C8[6] (270°)"]
    act = RepAction(irrep(SO2(), 1))
    with pytest.raises(InvalidArgument, match="infinite"):
        check_equivariance(lambda v: v, torch.randn(1, 2), act, act, elements=[1])
    with pytest.raises(InvalidArgument, match="empty"):
        check_equivariance(lambda x: x, _img(), ROT8, ROT8, elements=[])


# ------------------------------------------------------------------------------ bad input
def test_inputs_that_do_not_fit_the_action_raise_naming_both_sides():
    with pytest.raises(ShapeMismatch, match="square"):
        check_equivariance(lambda x: x, torch.rand(1, 1, 5, 6), ROT4, ROT4)
    act = RepAction(irrep(SO2(), 1))
    with pytest.raises(ShapeMismatch, match=r"expected trailing shape \(2,\).*\(3, 5\)"):
        check_equivariance(lambda v: v, torch.randn(3, 5), act, act)


def test_missing_actions_say_how_to_declare_them():
    with pytest.raises(InvalidArgument, match="in_rep"):
        check_equivariance(nn.Identity(), _img())


def test_bad_options_are_rejected():
    with pytest.raises(InvalidArgument, match="mode"):
        check_equivariance(lambda x: x, _img(), ROT4, ROT4, mode="training")
    with pytest.raises(InvalidArgument, match="dtype"):
        check_equivariance(lambda x: x, _img(), ROT4, ROT4, dtype="int64")


def test_a_raising_module_is_an_error_and_the_other_elements_go_on():
    calls = {"n": 0}

    def flaky(x):
        calls["n"] += 1
        if calls["n"] == 3:  # the reference is call 1, element 0 call 2, element 1 call 3
            raise RuntimeError("boom")
        return x

    r = check_equivariance(flaky, _img(), ROT4, ROT4)
    assert r.status == "error"
    assert [e.status for e in r.elements] == ["passed", "error", "passed", "passed"]
    assert "RuntimeError: boom" in r.elements[1].reason
    assert "C4[1]" in r.reason


def test_nan_and_inf_are_errors_with_counts():
    r = check_equivariance(lambda x: x / 0, _img(), ROT4, ROT4)
    assert r.status == "error" and "not finite" in r.reason and "Inf" in r.reason
    calls = {"n": 0}

    def sometimes_nan(x):
        calls["n"] += 1
        return x * float("nan") if calls["n"] == 2 else x

    r = check_equivariance(sometimes_nan, _img(), ROT4, ROT4)
    assert r.elements[0].status == "error" and "NaN" in r.elements[0].reason
    assert all(e.passed for e in r.elements[1:])


def test_shape_changes_are_errors():
    calls = {"n": 0}

    def grows(x):
        calls["n"] += 1
        return torch.nn.functional.pad(x, (1, 1, 1, 1)) if calls["n"] == 3 else x

    r = check_equivariance(grows, _img(), ROT4, ROT4)
    assert r.status == "error"
    assert "changed shape" in r.elements[1].reason
    r = check_equivariance(lambda x: x[..., :-1], _img(), ROT4, ROT4)
    assert r.status == "error" and "does not fit out_action" in r.reason


# ------------------------------------------------------------------------------ modes
class _Recorder(nn.Module):
    def __init__(self):
        super().__init__()
        self.inner = nn.Identity()
        self.seen: list[bool] = []

    def forward(self, x):
        self.seen.append(self.training)
        return self.inner(x)


def test_modules_run_in_eval_mode_and_get_their_mode_back():
    m = _Recorder()
    m.train()
    m.inner.eval()  # mixed modes must come back exactly
    r = check_equivariance(m, _img(), ROT4, ROT4)
    assert r.passed and r.mode == "eval"
    assert m.seen and not any(m.seen)
    assert m.training and not m.inner.training


def test_mode_is_restored_even_when_the_module_raises():
    class Boom(nn.Module):
        def forward(self, x):
            raise ValueError("nope")

    m = Boom().train()
    r = check_equivariance(m, _img(), ROT4, ROT4)
    assert r.status == "error" and "ValueError: nope" in r.reason
    assert m.training
    with pytest.raises(KeyError):
        with module_mode(m, "eval"):
            assert not m.training
            raise KeyError("x")
    assert m.training


def test_dropout_seeded_identically_is_checked_and_fails_for_per_pixel_masks():
    m = nn.Dropout(0.5)
    r = check_equivariance(m, _img(), ROT4, ROT4, mode="train", stochastic="seeded")
    assert r.status == "failed"  # the mask does not rotate with the image: honestly not equivariant
    assert r.elements[0].passed  # but the identity agrees: the reseeding works
    state = torch.random.get_rng_state()
    check_equivariance(m, _img(), ROT4, ROT4, mode="train", stochastic="seeded")
    assert torch.equal(state, torch.random.get_rng_state()), "the global RNG state must be restored"


# ------------------------------------------------------------------------------ dtypes
def test_dtype_runs_a_deep_copy_and_leaves_the_module_alone():
    conv = _symmetric_conv()
    r = check_equivariance(conv, _img(s=17), ROT4, ROT4, dtype=torch.float64)
    assert r.dtype == "float64" and r.passed
    assert conv.weight.dtype == torch.float32
    # An upcast float32 module gets the float32 tolerance, and says why.
    assert "built in float32" in r.elements[1].tolerance.why
    built64 = _symmetric_conv(torch.float64)
    r64 = check_equivariance(built64, _img(s=17, dtype=torch.float64), ROT4, ROT4)
    assert r64.elements[1].tolerance.rtol < r.elements[1].tolerance.rtol
    assert max(e.rel_max for e in r64.elements) < 1e-14


def test_float64_check_of_an_escnn_module_does_not_poison_escnn_cache():
    from escnn import gspaces
    from escnn import nn as enn

    gs = gspaces.rot2dOnR2(4)
    t_in, t_out = enn.FieldType(gs, [gs.trivial_repr]), enn.FieldType(gs, [gs.regular_repr])
    conv = enn.R2Conv(t_in, t_out, 3, padding=1)
    r = check_equivariance(conv, _img(s=9), dtype="float64")
    assert r.passed, format_result(r)
    later = enn.R2Conv(t_in, t_out, 3, padding=1)  # shares escnn's cached basis
    later(enn.GeometricTensor(_img(s=9), t_in))  # would raise "expected Float but found Double"
    # An escnn module in eval mode caches a filter with autograd history: still copied for float64.
    conv.eval()
    assert check_equivariance(conv, _img(s=9), dtype="float64").passed
    assert not conv.training and conv.weights.dtype == torch.float32
    # GeometricTensor inputs and escnn declarations need nothing else.
    r = check_equivariance(conv, enn.GeometricTensor(_img(s=9), t_in))
    assert r.passed and r.in_action.startswith("FieldTypeAction")


# ------------------------------------------------------------------------------ precision
def test_precision_verdicts_rounding_and_structural():
    r = check_equivariance(_symmetric_conv(), _img(s=17), ROT4, ROT4, precision=True)
    assert r.precision.verdict == "rounding", r.precision
    torch.manual_seed(0)
    broken = nn.Conv2d(1, 1, 3, padding=1)
    r = check_equivariance(broken, _img(s=17), ROT4, ROT4, precision=True)
    assert r.precision.verdict == "structural"
    assert r.precision.ratio < 10


# ------------------------------------------------------------------------------ assert and format
def test_assert_equivariant_raises_an_actionable_message():
    torch.manual_seed(0)
    broken = nn.Conv2d(1, 1, 3, padding=1)
    with pytest.raises(AssertionError) as info:
        assert_equivariant(broken, _img(s=9), ROT8, ROT8)
    msg = str(info.value)
    assert "FAILED" in msg
    assert "worst: C8[" in msg and "exact element" in msg and "output index [" in msg
    assert "x what the tolerance allows" in msg
    assert "tolerance: float32, exact element" in msg and "rounding only" in msg
    assert "exact elements: 4" in msg and "approximate elements: 4" in msg
    assert "verdict structural" in msg
    assert "trace_equivariance" not in msg  # one layer, nothing inside it to blame: no trace hint (issue 19)


def test_assert_equivariant_hides_itself_and_returns_passing_results():
    r = assert_equivariant(lambda x: x, _img(), ROT4, ROT4)
    assert isinstance(r, CheckResult) and r.passed
    from eqcheck.check import api as check

    assert check.assert_equivariant.__code__.co_varnames.count("__tracebackhide__") == 1


def test_untested_is_not_a_pass_for_assert():
    with pytest.raises(AssertionError, match="UNTESTED"):
        assert_equivariant(nn.Dropout(0.3), _img(), ROT4, ROT4, mode="train")


def test_identity_failure_gets_its_own_hint():
    gen = torch.Generator().manual_seed(0)
    r = check_equivariance(lambda x: x + torch.rand(x.shape, generator=gen), _img(), ROT4, ROT4)
    assert "fails even at the identity" in format_result(r)


# ------------------------------------------------------------------------------ JSON
def test_json_round_trip_and_schema_keys():
    torch.manual_seed(0)
    r = check_equivariance(nn.Conv2d(1, 1, 3, padding=1), _img(), ROT8, ROT8, precision=True, name="conv")
    d = json.loads(r.to_json_string())
    for key in ("name", "test", "model", "stage", "group", "in_action", "out_action", "dtype", "status",
                "reason", "tolerance", "elements", "worst", "precision", "exact", "approximate"):
        assert key in d
    e = d["elements"][0]
    for key in ("label", "radians", "exact", "abs_max", "abs_mean", "rel_max", "rel_mean", "eps_units",
                "worst_index", "passed", "tolerance"):
        assert key in e
    assert set(d["precision"]) >= {"float32_rel", "float64_rel", "ratio", "verdict"}
    back = CheckResult.from_json(d)
    assert back.to_json() == r.to_json()


def test_infinite_errors_survive_json():
    calls = {"n": 0}

    def appears(x):  # zero everywhere, except on one transformed input
        calls["n"] += 1
        return x * 0 + (1.0 if calls["n"] == 3 else 0.0)

    r = check_equivariance(appears, _img(), ROT4, ROT4)
    assert r.status == "failed"
    assert r.elements[1].rel_max == math.inf and r.elements[0].rel_max == 0
    text = r.to_json_string()
    assert '"rel_max": "inf"' in text
    assert CheckResult.from_json(text).elements[1].rel_max == math.inf


def test_batchnorm_without_running_stats_uses_batch_statistics_even_in_eval():
    bn = nn.BatchNorm2d(1, track_running_stats=False)
    r = check_equivariance(bn, _img(b=3), ROT4, ROT4, orbit_batch=False)
    assert r.status == "untested" and "batch statistics" in r.reason
    r = check_equivariance(bn, _img(b=3), ROT4, ROT4)  # an orbit batch is built automatically
    assert r.passed and "orbit batch of 12" in r.reason


def test_bare_representations_act_on_the_trailing_axes_that_fit():
    from eqcheck import SO3, vector

    rep = 4 * vector(SO3())

    class Points(nn.Module):
        in_rep = out_rep = rep  # declared as a bare representation of dimension 12

        def forward(self, p):  # (B, 4, 3)
            return 2 * p

    x = torch.randn(2, 4, 3, dtype=torch.float64)
    r = check_equivariance(Points(), x, n_samples=2, precision=True)
    assert r.passed and "shape" not in r.reason
    assert r.precision.verdict == "rounding"


# ------------------------------------------------------------------------------ never pass on nothing
def test_an_empty_batch_is_refused_and_the_same_module_fails_on_a_real_one():
    noise = lambda t: torch.randn_like(t)  # noqa: E731 - the issue's reproduction, as typed
    with pytest.raises(InvalidArgument, match="inputs have no entries.*cannot pass"):
        check_equivariance(noise, torch.rand(0, 1, 9, 9), ROT4, ROT4)
    assert check_equivariance(noise, _img(), ROT4, ROT4).status == "failed"  # negative control


def test_a_zero_size_output_is_untested_never_passed():
    r = check_equivariance(lambda t: t[:, :0], _img(), ROT4, ROT4)
    assert r.status == "untested" and "has no entries" in r.reason
    with pytest.raises(AssertionError, match="UNTESTED"):
        assert_equivariant(lambda t: t[:, :0], _img(), ROT4, ROT4)
    assert check_equivariance(lambda t: t[:, :1], _img(), ROT4, ROT4).status == "passed"  # same, non-empty


def test_element_indices_that_would_wrap_are_refused_with_the_fix():
    with pytest.raises(InvalidArgument, match=r"elements\[0\]=7: expected an index 0 <= k < 4 of C4.*C4\[3\].*pass 3"):
        check_equivariance(lambda x: x, _img(), ROT4, ROT4, elements=[7, -1, 4])
    with pytest.raises(InvalidArgument, match=r"elements\[0\]=-1.*wrap to C4\[3\]"):
        check_equivariance(lambda x: x, _img(), ROT4, ROT4, elements=[-1])
    r = check_equivariance(lambda x: x, _img(), ROT4, ROT4, elements=[3, 3, 0])
    assert [e.label for e in r.elements] == ["C4[3] (270°)", "C4[3] (270°)", "C4[0] (0°)"]
