"""A unit-free verdict: rescaling the data never changes a check's verdict (issue 10, item 4).

For a module homogeneous of degree d, ``f(c x) = c^d f(x)``: the error ``f(g.cx) - g.f(cx)``
scales by ``c^d`` and so must the bound. The property: inputs scaled by ``10^k``, ``k = -6..6``,
give the verdict of ``k = 0``, for correct and for broken modules alike, in float32 and float64.
And a defect 1000x smaller than the outputs is still a (structural) failure at every scale, which
the old absolute floor ``atol = 1e-6`` hid on small outputs.
"""

from __future__ import annotations

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from torch import nn

from eqcheck import SO2, SO3, C, ImageRotation, PointsRotation, RepAction, check_equivariance, irrep

# eqcheck's own unit tests: their deliberately broken functions are no claim about the project.
pytestmark = pytest.mark.eqcheck_no_record

ROT4 = ImageRotation(C(4))
ROT8 = ImageRotation(C(8))  # 45-degree elements interpolate: the approximate tolerance path
VEC2 = RepAction(irrep(SO2(), 1))
PTS3 = PointsRotation(SO3())
KS = range(-6, 7)


def _conv(symmetric: bool, dtype: torch.dtype) -> nn.Conv2d:
    """A bias-free 3x3 conv: C4-symmetric kernel (equivariant) or a fixed asymmetric one (broken)."""
    conv = nn.Conv2d(1, 1, 3, padding=1, bias=False).to(dtype)
    if symmetric:
        k = torch.tensor([[1.0, 2.0, 1.0], [2.0, 4.0, 2.0], [1.0, 2.0, 1.0]]) / 7.3
    else:
        k = torch.tensor([[0.3, -1.0, 0.2], [0.7, 0.5, -0.4], [0.1, 0.9, -0.6]])
    with torch.no_grad():
        conv.weight.copy_(k.to(dtype)[None, None])
    return conv


def _case(name: str, dtype: torch.dtype):
    """(module, action, input shape, expected status at k=0): linear and homogeneous, good and broken."""
    j = torch.tensor([[0.0, -1.0], [1.0, 0.0]], dtype=dtype)
    m_good = 1.7 * torch.eye(2, dtype=dtype) + 0.4 * j  # commutes with every rotation of the plane
    m_bad = torch.tensor([[1.0, 0.3], [0.0, 2.0]], dtype=dtype)
    cases = {
        "linear conv, symmetric": (_conv(True, dtype), ROT4, (2, 1, 9, 9), "passed"),
        "linear conv, asymmetric": (_conv(False, dtype), ROT4, (2, 1, 9, 9), "failed"),
        "linear conv, symmetric, C8": (_conv(True, dtype), ROT8, (2, 1, 9, 9), "passed"),
        "degree-2 conv, symmetric": (lambda x, c=_conv(True, dtype): c(x) * c(x).abs(), ROT4, (2, 1, 9, 9), "passed"),
        "degree-2 conv, asymmetric": (lambda x, c=_conv(False, dtype): c(x) ** 2, ROT4, (2, 1, 9, 9), "failed"),
        "linear plane map, commuting": (lambda v: v @ m_good.T, VEC2, (5, 2), "passed"),
        "linear plane map, shear": (lambda v: v @ m_bad.T, VEC2, (5, 2), "failed"),
        "degree-2 points, |p| p": (lambda p: p.norm(dim=-1, keepdim=True) * p, PTS3, (4, 6, 3), "passed"),
        "degree-2 points, p_x p": (lambda p: p[..., :1] * p, PTS3, (4, 6, 3), "failed"),
    }
    return cases[name]


CASES = [
    "linear conv, symmetric", "linear conv, asymmetric", "linear conv, symmetric, C8",
    "degree-2 conv, symmetric", "degree-2 conv, asymmetric",
    "linear plane map, commuting", "linear plane map, shear", "degree-2 points, |p| p", "degree-2 points, p_x p",
]


def _verdicts(name: str, dtype: torch.dtype, seed: int) -> dict[int, str]:
    fn, act, shape, expected = _case(name, dtype)
    x = torch.rand(shape, generator=torch.Generator().manual_seed(seed), dtype=torch.float64) - 0.5
    out = {}
    for k in KS:
        r = check_equivariance(fn, (x * 10.0**k).to(dtype), act, act, n_samples=3, seed=seed)
        out[k] = r.status
    assert out[0] == expected, (name, out)
    return out


@given(name=st.sampled_from(CASES), dtype=st.sampled_from([torch.float32, torch.float64]),
       seed=st.integers(0, 2**16))
def test_rescaling_the_inputs_never_changes_the_verdict(name, dtype, seed):
    verdicts = _verdicts(name, dtype, seed)
    assert set(verdicts.values()) == {verdicts[0]}, (name, dtype, verdicts)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_every_case_at_every_scale(dtype):
    """The same sweep, exhaustively over the cases (the property draws them at random)."""
    for name in CASES:
        verdicts = _verdicts(name, dtype, seed=0)
        assert set(verdicts.values()) == {verdicts[0]}, (name, dtype, verdicts)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_a_bias_1000x_smaller_than_the_outputs_is_a_structural_failure_at_every_scale(dtype):
    x0 = torch.randn(4, 6, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    for k in KS:
        x = (x0 * 10.0**k).to(dtype)
        out_scale = float(2 * x.abs().max())
        bias = torch.tensor([1.0, -0.5, 0.25], dtype=dtype) * 1e-3 * out_scale  # a constant vector: not rotated

        def biased(p, bias=bias):
            return 2 * p + bias

        r = check_equivariance(biased, x, PTS3, PTS3, n_samples=4, precision=True)
        assert r.status == "failed", (k, dtype, [(e.label, e.rel_max, e.ratio) for e in r.elements])
        assert r.precision.verdict == "structural", (k, dtype, r.precision)
        assert r.worst.ratio > 5, (k, r.worst.ratio)
        # The correct module (no bias) passes at the same scale: the failure is the bias.
        assert check_equivariance(lambda p: 2 * p, x, PTS3, PTS3, n_samples=4).status == "passed"


def test_an_absolute_floor_hides_the_same_bias_on_small_outputs():
    """Why the defaults have none: the old float32 floor atol=1e-6 passes the biased module once
    its outputs are small (here ~2e-4), and the unit-free default does not."""
    x = torch.randn(4, 6, 3, generator=torch.Generator().manual_seed(1)) * 1e-4
    bias = torch.tensor([1.0, -0.5, 0.25]) * 1e-3 * float(2 * x.abs().max())
    old = check_equivariance(lambda p: 2 * p + bias, x, PTS3, PTS3, n_samples=4, atol=1e-6)
    assert old.status == "passed"
    assert "absolute floor in output units" in old.elements[0].tolerance.why
    new = check_equivariance(lambda p: 2 * p + bias, x, PTS3, PTS3, n_samples=4)
    assert new.status == "failed"
    assert "no absolute floor" in new.elements[0].tolerance.why


def test_exactly_zero_outputs_are_untested_and_a_zero_reference_is_not_a_free_pass():
    x = torch.rand(2, 1, 9, 9)
    r = check_equivariance(lambda t: t * 0, x, ROT4, ROT4)
    assert r.status == "untested" and "exactly zero at every element" in r.reason
    assert "exactly zero field must match exactly" in r.elements[0].tolerance.why
    # Negative control: zero on x, non-zero on a rotated input: an infinite relative error, failed.
    calls = {"n": 0}

    def appears(t):
        calls["n"] += 1
        return t * 0 + (1e-30 if calls["n"] == 3 else 0.0)

    r = check_equivariance(appears, x, ROT4, ROT4)
    assert r.status == "failed" and r.elements[1].ratio == float("inf")
