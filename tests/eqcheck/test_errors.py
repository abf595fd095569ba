"""eqcheck.errors: the hierarchy and the check_* validators name the argument and its value."""

import math

import pytest
import torch

from eqcheck import errors as E


def test_hierarchy():
    assert issubclass(E.InvalidArgument, E.EqcheckError) and issubclass(E.InvalidArgument, ValueError)
    assert issubclass(E.ShapeMismatch, E.EqcheckError) and issubclass(E.ShapeMismatch, ValueError)


def test_int_checks():
    assert E.check_int(3, "n") == 3
    with pytest.raises(E.InvalidArgument, match=r"n must be an integer, got True"):
        E.check_int(True, "n")
    with pytest.raises(E.InvalidArgument, match=r"n must be an integer >= 1, got n=0"):
        E.check_positive_int(0, "n")


def test_float_and_choice_checks():
    assert E.check_finite_float(2, "x") == 2.0
    with pytest.raises(E.InvalidArgument, match=r"x must be finite, got x=nan"):
        E.check_finite_float(math.nan, "x")
    with pytest.raises(E.InvalidArgument, match=r"mode must be one of \['a', 'b'\], got mode='c'"):
        E.check_one_of("c", ["a", "b"], "mode")
    with pytest.raises(E.InvalidArgument, match="must be int, got 'x' of type str"):
        E.check_type("x", int, "k")


def test_shape_checks():
    with pytest.raises(E.ShapeMismatch, match=r"expected a tensor of shape \(\.\.\., C, H, W\) \(at least 3 axes\), got shape \(4, 4\)"):
        E.check_ndim_at_least((4, 4), 3, "img", "(..., C, H, W)")
    with pytest.raises(E.ShapeMismatch, match=r"expected size 3 on axis -1, got 2 .*; transpose"):
        E.check_dim_size((5, 2), -1, 3, "points", "transpose")
    E.check_trailing_shape((2, 954, 3), (954, 3), "verts")
    with pytest.raises(E.ShapeMismatch, match=r"expected trailing shape \(954, 3\)"):
        E.check_trailing_shape((2, 953, 3), (954, 3), "verts")
    with pytest.raises(E.InvalidArgument, match="floating-point"):
        E.check_floating(torch.zeros(2, dtype=torch.int64), "x")
