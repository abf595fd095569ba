"""predict's reader and non-finite or one-valued images (issue 21, eqhand.pixels): a float TIFF with
one +inf pixel is refused naming the file and the count, not turned into an all-black input."""

import numpy as np
import pytest
from PIL import Image

from eqhand.apps.predict import load_image
from eqhand.pixels import BadPixels


def _tiff(path, bad):
    a = np.linspace(0.0, 1.0, 16 * 16, dtype=np.float32).reshape(16, 16)
    for (y, x), v in bad.items():
        a[y, x] = v
    Image.fromarray(a, mode="F").save(path)
    return a


def test_one_infinite_pixel_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "one inf.tif"
    _tiff(path, {(3, 5): np.inf})
    with pytest.raises(BadPixels, match=r"one inf.tif has 1 non-finite pixel\(s\) of 256 \(1 \+inf\);.*"
                                        r"--allow-nonfinite"):
        load_image(path, 16)


def test_allowed_non_finite_pixels_are_replaced_and_the_image_kept(tmp_path):
    path = tmp_path / "nan.tif"
    a = _tiff(path, {(0, 0): np.nan, (1, 1): np.nan, (8, 8): np.inf})
    tensor, _, notices = load_image(path, 16, allow_nonfinite=True)
    assert any(n.startswith("replaced 3 non-finite pixel(s) of 256 (2 NaN, 1 +inf)") for n in notices)
    grey = tensor[0].numpy()
    assert grey.max() > 0.9 and grey[15, 15] > grey[0, 15] > 0  # scaled by the largest finite value, not by inf
    assert np.array_equal(tensor[0], tensor[1])  # exact by construction: the grey channel is copied
    finite = np.isfinite(a)
    clean = np.where(finite, a, 0.0).astype(np.float64)
    expected = np.clip(clean / clean.max() * 255 + 0.5, 0, 255).astype(np.uint8)  # the reader's own scaling
    got = (grey * 255).round().astype(np.int16)[finite]
    assert np.abs(got - expected[finite].astype(np.int16)).max() <= 1  # a grey level: rounding at .5 may differ


def test_an_image_of_one_value_is_refused_unless_allowed(tmp_path):
    path = tmp_path / "blank.png"
    Image.new("RGB", (32, 32), (12, 34, 56)).save(path)
    with pytest.raises(BadPixels, match=r"blank.png is degenerate: all 1024 pixel\(s\) have the same value "
                                        r"\(12, 34, 56\)"):
        load_image(path, 16)
    _, _, notices = load_image(path, 16, allow_nonfinite=True)
    assert any("predicted anyway (--allow-nonfinite)" in n for n in notices)
