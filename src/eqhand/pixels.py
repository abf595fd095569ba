"""Pixels a model can look at: finite, and not all one value.

A float image (a 32-bit TIFF, Pillow mode ``F``) may hold NaN or infinite pixels; scaled by its
maximum, one ``+inf`` makes the whole input black, and the mesh predicted from it means nothing.
An image whose pixels all have one value (a failed export, a blank frame) shows no hand either.
:func:`check_finite` and :func:`check_not_constant` refuse both with one line naming the file and
the count of bad pixels (:class:`BadPixels`), unless ``allow`` (``--allow-nonfinite``): then
non-finite values are replaced (NaN and ``-inf`` by the smallest finite value, ``+inf`` by the
largest; 0 where none is finite) and a notice says so.

Identity: after ``a, notes = check_finite(a, path, allow=True)``, ``np.isfinite(a).all()``, and the
finite pixels are unchanged.
"""

from __future__ import annotations

import os

import numpy as np

from eqhand.errors import EqhandError

__all__ = ["BadPixels", "check_finite", "check_not_constant", "ALLOW_OPTION"]

#: The command-line option that lets such images through.
ALLOW_OPTION = "--allow-nonfinite"


class BadPixels(EqhandError, ValueError):
    """An image holds non-finite pixels (NaN, infinity) or pixels that all have one value."""


def _pixel_count(a: np.ndarray) -> int:
    return int(a.shape[0] * a.shape[1]) if a.ndim >= 2 else int(a.size)


def check_finite(a: np.ndarray, path: str | os.PathLike, *, allow: bool = False) -> tuple[np.ndarray, list[str]]:
    """``(a, notices)`` with ``a``'s non-finite values replaced when ``allow``; :class:`BadPixels` when
    there are some and not ``allow``. ``a``: ``(H, W)`` or ``(H, W, C)``; integer arrays pass as they are."""
    if not np.issubdtype(a.dtype, np.floating):
        return a, []
    finite = np.isfinite(a)
    bad = ~finite if a.ndim < 3 else ~finite.all(axis=-1)
    n = int(bad.sum())
    if n == 0:
        return a, []
    nan, pos, neg = int(np.isnan(a).sum()), int(np.isposinf(a).sum()), int(np.isneginf(a).sum())
    kinds = ", ".join(f"{c} {k}" for c, k in ((nan, "NaN"), (pos, "+inf"), (neg, "-inf")) if c)
    total = _pixel_count(a)
    if not allow:
        raise BadPixels(f"{path} has {n} non-finite pixel(s) of {total} ({kinds})",
                        expected="finite pixel values",
                        fix=f"repair the image, or pass {ALLOW_OPTION} to replace them (NaN and -inf by the smallest "
                            "finite value, +inf by the largest)")
    values = a[finite]
    lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 0.0)
    out = np.nan_to_num(a, nan=lo, posinf=hi, neginf=lo)
    return out, [f"replaced {n} non-finite pixel(s) of {total} ({kinds}): NaN and -inf by {lo:.6g}, +inf by {hi:.6g} "
                 f"({ALLOW_OPTION})"]


def check_not_constant(a: np.ndarray, path: str | os.PathLike, *, allow: bool = False) -> list[str]:
    """Notices (``[]`` for an image with at least two different pixels); :class:`BadPixels` for one
    whose pixels all have one value, unless ``allow`` (then a notice)."""
    total = _pixel_count(a)
    if total == 0:
        return []
    flat = a.reshape(total, -1)
    if not (flat == flat[0]).all():
        return []
    value = flat[0].tolist()
    shown = value[0] if len(value) == 1 else tuple(value)
    if not allow:
        raise BadPixels(f"{path} is degenerate: all {total} pixel(s) have the same value {shown}, so it shows no hand",
                        fix=f"check the file (a failed export or a blank frame?), or pass {ALLOW_OPTION} to predict "
                            "on it anyway")
    return [f"all {total} pixel(s) have the same value {shown}: predicted anyway ({ALLOW_OPTION})"]
