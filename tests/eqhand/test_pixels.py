"""Non-finite and degenerate pixels (eqhand.pixels, issue 21): refused naming the file and the count,
or replaced with a notice under --allow-nonfinite."""

import numpy as np
import pytest

from eqhand.errors import EqhandError
from eqhand.pixels import BadPixels, check_finite, check_not_constant


def test_one_infinite_pixel_is_refused_with_the_count():
    a = np.linspace(0, 1, 64, dtype=np.float32).reshape(8, 8)
    a[3, 4] = np.inf
    with pytest.raises(BadPixels, match=r"^in.tif has 1 non-finite pixel\(s\) of 64 \(1 \+inf\); expected finite "
                                        r"pixel values; repair the image, or pass --allow-nonfinite") as refused:
        check_finite(a, "in.tif")
    assert isinstance(refused.value, EqhandError)


def test_replacement_keeps_the_finite_pixels_and_says_so():
    a = np.linspace(0, 1, 64, dtype=np.float32).reshape(8, 8)
    a[5, :3] = np.nan
    a[1, 1] = -np.inf
    a[2, 2] = np.inf
    out, notes = check_finite(a, "in.tif", allow=True)
    finite = np.isfinite(a)
    assert np.isfinite(out).all() and np.array_equal(out[finite], a[finite])  # exact: untouched values
    assert out[2, 2] == a[finite].max() and out[1, 1] == a[finite].min() and (out[5, :3] == a[finite].min()).all()
    assert notes == ["replaced 5 non-finite pixel(s) of 64 (3 NaN, 1 +inf, 1 -inf): NaN and -inf by 0, +inf by 1 "
                     "(--allow-nonfinite)"]


def test_colour_pixels_count_once_and_integers_pass():
    a = np.zeros((4, 4, 3), np.float64)
    a[0, 0] = np.nan  # one pixel, three channels
    with pytest.raises(BadPixels, match=r"has 1 non-finite pixel\(s\) of 16 \(3 NaN\)"):
        check_finite(a, "x")
    u8 = np.zeros((4, 4, 3), np.uint8)
    assert check_finite(u8, "x")[0] is u8


def test_an_image_of_one_value_is_degenerate():
    with pytest.raises(BadPixels, match=r"x.png is degenerate: all 16 pixel\(s\) have the same value \(7, 7, 7\)"):
        check_not_constant(np.full((4, 4, 3), 7, np.uint8), "x.png")
    assert check_not_constant(np.full((4, 4), 0.5), "x", allow=True) == [
        "all 16 pixel(s) have the same value 0.5: predicted anyway (--allow-nonfinite)"]
    varied = np.zeros((4, 4, 3), np.uint8)
    varied[1, 2, 0] = 1
    assert check_not_constant(varied, "x") == []
