"""The one pipeline: every entry point reads its dtype through ``prepare`` (so ``--eqcheck-dtype``
reaches all of them), takes ``settings=``, and keeps the user's module untouched."""

from __future__ import annotations

import pytest
import torch

import eqcheck
from eqcheck import (
    BandLimitedField,
    C,
    CheckSettings,
    ImageRotation,
    InvalidArgument,
    Labels,
    Trivial,
    check_equivariance,
    check_refined,
    check_rendered,
    lie_derivative,
    lie_derivative_layers,
    trace_equivariance,
)
from eqcheck.check.plan import conclude, entry_settings
from eqcheck.results import recorder as collect
from eqcheck.results.checks import CheckResult, ElementRecord

pytestmark = pytest.mark.eqcheck_no_record

G = C(4)
ROT = ImageRotation(G)


class Scale(torch.nn.Module):
    """``y = w x`` with a float32 parameter ``w``: equivariant under any linear action; remembers the
    dtypes of the inputs it saw."""

    def __init__(self):
        super().__init__()
        self.w = torch.nn.Parameter(torch.tensor(1.5))
        self.seen: list[torch.dtype] = []

    def forward(self, x):
        self.seen.append(x.dtype)
        return self.w * x


class Total(Scale):
    """``sum(w x)`` per sample: invariant (for the rendered checks, whose output action is Trivial)."""

    def forward(self, x):
        return super().forward(x).sum((-3, -2, -1))[:, None]


def _img():
    return torch.rand(2, 1, 9, 9, generator=torch.Generator().manual_seed(0))


FIELD = BandLimitedField(1, 2.0, seed=0)


def _render(size=16):
    return lambda g: FIELD.render(g, size, dtype=torch.float32)


def _run(entry, settings=None):
    """Run ``entry`` on a fresh float32 module; returns the module (``seen`` holds what its copy saw
    when the run used a copy: then the module itself saw nothing) and the result."""
    s = {} if settings is None else {"settings": settings}
    if entry == "check_equivariance":
        m = Scale()
        return m, check_equivariance(m, _img(), ROT, ROT, **s)
    if entry == "trace_equivariance":
        m = torch.nn.Sequential(eqcheck.declare(Scale(), ROT, ROT))  # a layer to compare (none: untested)
        return m[0], trace_equivariance(m, _img(), G.element(index=1), in_action=ROT, **s)
    if entry == "lie_derivative":
        m = Scale()
        return m, lie_derivative(m, _img(), out="image", **s)
    if entry == "lie_derivative_layers":
        m = torch.nn.Sequential(Scale())
        return m[0], lie_derivative_layers(m, _img(), **s)
    if entry == "check_rendered":
        m = Total()
        return m, check_rendered(m, _render(), Trivial(G), [0, 2], group=G, **s)
    m = Total()
    return m, check_refined(m, lambda size: _render(size), Trivial(G), [0, 2], [16, 24], group=G,
                            level_of=FIELD.cycles_per_pixel, **s)


ENTRIES = ["check_equivariance", "trace_equivariance", "lie_derivative", "lie_derivative_layers", "check_rendered",
           "check_refined"]


@pytest.fixture
def session_float64():
    """What ``--eqcheck-dtype float64`` does: the session default, restored afterwards."""
    before = collect.get_default("dtype")
    collect.set_defaults(dtype="float64")
    yield
    collect.set_defaults(dtype=before)


def _dtype_of(result):
    if isinstance(result, list):  # lie_derivative_layers: LieResults carry no dtype
        return None
    return getattr(result, "dtype", None)


@pytest.mark.parametrize("entry", ENTRIES)
def test_the_session_dtype_reaches_every_entry_point(entry, session_float64):
    module, result = _run(entry)
    # the float32 module was deep-copied and cast: the user's module is untouched and saw nothing
    assert module.w.dtype == torch.float32 and module.w.item() == pytest.approx(1.5, abs=1e-12)
    assert module.seen == []
    if _dtype_of(result) is not None:
        assert _dtype_of(result) == "float64", result
    statuses = [r.status for r in result] if isinstance(result, list) else [getattr(result, "status", "measured")]
    assert all(st in ("passed", "measured") for st in statuses), result


@pytest.mark.parametrize("entry", ENTRIES)
def test_without_a_session_dtype_the_inputs_dtype_is_kept(entry):
    """The control: the same call without the default runs the module itself, in float32."""
    assert collect.get_default("dtype") is None
    module, result = _run(entry)
    assert module.seen and set(module.seen) == {torch.float32}
    if _dtype_of(result) is not None:
        assert _dtype_of(result) == "float32"


@pytest.mark.parametrize("entry", ENTRIES)
def test_every_entry_point_takes_settings(entry):
    module, result = _run(entry, CheckSettings(dtype="float64", labels=Labels(model="toy", name="named")))
    assert module.seen == []  # run on a float64 copy
    first = result[0] if isinstance(result, list) else result
    assert first.model == "toy"
    if hasattr(first, "name"):
        assert first.name == "named"


def test_labels_are_their_own_value_and_the_old_keywords_still_set_them():
    s = CheckSettings(model="EMLP", stage="encoder", rtol=1e-3)
    assert s.labels == Labels(model="EMLP", stage="encoder") and s.model == "EMLP" and s.name is None
    assert s.replace(name="n").labels == Labels(name="n", model="EMLP", stage="encoder")
    assert s.replace(rtol=2e-3).labels == s.labels
    assert CheckSettings.build(None, name="x").name == "x"
    with pytest.raises(InvalidArgument, match="model must be str"):
        CheckSettings(model=3)
    with pytest.raises(InvalidArgument, match="labels must be an eqcheck Labels"):
        CheckSettings(labels="EMLP")


def test_model_is_a_label_never_a_module():
    assert entry_settings(None, {"model_name": "old spelling"}).model == "old spelling"
    with pytest.raises(InvalidArgument, match="model= is the model's label"):
        entry_settings(None, {"model": torch.nn.Identity()})
    r = trace_equivariance(torch.nn.Sequential(Scale()), _img(), G.element(index=1), in_action=ROT,
                           model_name="round two", record=False)
    assert r.model == "round two"


def _result(*statuses):
    res = CheckResult(name="n", group="C4", in_action="a", out_action="b", dtype="float32", status="passed")
    res.elements = [ElementRecord(label=f"e{i}", radians=0.0, exact=True, status=st, reason=f"why {i}")
                    for i, st in enumerate(statuses)]
    return res


def test_one_rule_for_the_status():
    assert conclude(_result("passed", "failed", "error")).status == "error"
    assert "1 of 3 elements could not be compared; first: e2: why 2" in conclude(_result("passed", "failed", "error")).reason
    assert conclude(_result("passed", "failed")).status == "failed"
    assert conclude(_result("passed", "passed"), [True, True]).status == "untested"
    assert conclude(_result("passed", "passed"), [True, False]).status == "passed"
    assert conclude(_result("passed", "untested")).status == "passed"  # measured, not judged


INNER = """
import torch
from eqcheck import BandLimitedField, C, ImageRotation, Trivial, check_rendered, lie_derivative, trace_equivariance

class Total(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.w = torch.nn.Parameter(torch.tensor(1.5))

    def forward(self, x):
        assert x.dtype == torch.float64, x.dtype
        return (self.w * x).sum((-3, -2, -1))[:, None]

def test_option_reaches_them():
    field = BandLimitedField(1, 2.0, seed=0)
    r = check_rendered(Total(), lambda g: field.render(g, 16, dtype=torch.float32), Trivial(C(4)), [0, 2])
    assert r.dtype == "float64" and r.status == "passed"
    x = torch.rand(1, 1, 9, 9)
    scale = torch.nn.Sequential(torch.nn.Conv2d(1, 1, 1))
    assert trace_equivariance(scale, x, C(4).element(index=1), in_action=ImageRotation(C(4))).dtype == "float64"
    lie_derivative(Total(), x)
"""


def test_the_plugin_option_itself(pytester):
    pytester.makepyfile(test_inner=INNER)
    pytester.runpytest_inprocess("--eqcheck-dtype", "float64", "--eqcheck-no-report",
                                 "-p", "no:cacheprovider").assert_outcomes(passed=1)
    assert collect.get_default("dtype") is None  # the inner session restored the default
