"""Numerical or structural: the float32-vs-float64 verdict."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from controls import escnn_c8_stack
from eqcheck import C, FieldTypeAction, ImageRotation, compare_precision
from eqcheck.check.precision import FLOAT64_FLOOR, STORED_FLOAT32_FLOOR, classify

# eqcheck's own unit tests: their deliberately broken functions are no claim about the project.
pytestmark = pytest.mark.eqcheck_no_record


def test_classify_rules():
    assert classify(3e-7, 1e-15).verdict == "rounding"  # shrinks by 3e8
    assert classify(0.0, 0.0).verdict == "rounding"  # exact in both
    assert classify(1e-3, 1e-13).verdict == "rounding"  # float64 at rounding level
    assert classify(0.4, 0.4).verdict == "structural"
    assert classify(0.4, 0.05).verdict == "structural"  # shrinks only 8x
    assert classify(0.4, 0.004).verdict == "inconclusive"  # shrinks 100x: neither
    assert classify(1e-3, 1e-6).verdict == "inconclusive"
    p = classify(1e-6, 2e-7)
    assert p.verdict == "structural" and p.ratio == pytest.approx(5.0, rel=1e-12)  # 1e-6 / 2e-7, computed
    up = classify(1e-6, 2e-7, upcast=True)  # float32 parameters carried into float64
    assert up.verdict == "rounding" and "float32" in up.reason
    assert classify(0.4, 0.4, upcast=True).verdict == "structural"
    assert FLOAT64_FLOOR < STORED_FLOAT32_FLOOR < 1e-4


def test_escnn_c8_stack_is_rounding_even_though_float64_does_not_shrink_it():
    """escnn samples kernel bases in float32: the float64 copy keeps ~1e-7 error (measured)."""
    net = escnn_c8_stack()
    x = torch.rand(2, 1, 17, 17, generator=torch.Generator().manual_seed(0))
    p = compare_precision(net, x, elements=[0, 2, 4, 6])
    assert p.verdict == "rounding", p
    assert 1e-8 < p.float64_rel < 1e-5 and p.float32_rel < 1e-5
    assert "exact" in p.basis and "float32" in p.reason


def test_broken_module_is_structural():
    torch.manual_seed(0)
    conv = nn.Conv2d(1, 2, 3, padding=1)
    p = compare_precision(conv, torch.rand(1, 1, 9, 9), ImageRotation(C(4)), ImageRotation(C(4)))
    assert p.verdict == "structural" and p.ratio < 10


def test_approximate_only_basis_is_explained():
    p = compare_precision(lambda x: x**2, torch.rand(1, 1, 9, 9, dtype=torch.float64), ImageRotation(C(8)),
                          ImageRotation(C(8)), elements=[1, 3])
    assert "approximate" in p.basis and "not rounding" in p.basis


def test_unavailable_when_float64_cannot_run():
    torch.manual_seed(0)
    conv = nn.Conv2d(1, 1, 3, padding=1)  # float32 weights inside a plain function: cannot be cast
    p = compare_precision(lambda x: conv(x), torch.rand(1, 1, 9, 9), ImageRotation(C(4)), ImageRotation(C(4)))
    assert p.verdict == "unavailable" and "float64 run" in p.reason


def test_field_type_actions_are_read_from_escnn_types():
    net = escnn_c8_stack()
    p = compare_precision(net, torch.rand(1, 1, 17, 17), FieldTypeAction(net.in_type),
                          FieldTypeAction(net.out_type), elements=[2])
    assert p.verdict == "rounding"
