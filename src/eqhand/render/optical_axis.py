"""The in-plane rotation about the optical axis and how it acts on each kind of data.

docs/CONVENTIONS.md: image content rotated counter-clockwise on screen by ``theta`` <=> camera-frame
points rotated by ``Rz(-theta)``, ``Rz(a) = [[cos a, -sin a, 0], [sin a, cos a, 0], [0, 0, 1]]``.

* :func:`rz_deg` builds ``Rz`` with **exact** entries (0, +-1) at multiples of 90 degrees, so that
  rotating float data by 90-degree multiples is an exact permutation with sign changes.
* :func:`rotate_points` applies ``points @ Rz(-theta).T`` (points as rows, ``(..., n, 3)``).
* :func:`rotate_image` rotates ``(..., H, W)`` (channels first) or ``(H, W, C)`` arrays
  counter-clockwise on screen: ``numpy.rot90`` at 90-degree multiples (exact), an interpolated
  resampling about the centre ``((H-1)/2, (W-1)/2)`` otherwise.
* :func:`rotate_pixels` moves pixel coordinates ``(u, v)`` the same way.

With y pointing down, on-screen counter-clockwise by ``theta`` maps the offset ``(x, y)`` from the
centre to ``(x cos theta + y sin theta, -x sin theta + y cos theta)``: that is ``Rz(-theta)``.
"""

from __future__ import annotations

import numpy as np

from eqcheck.actions.image import quarter_turns as _element_quarter_turns
from eqcheck.groups import SO2

__all__ = ["exact_cos_sin", "quarter_turns", "rz_deg", "rotate_points", "rotate_directions", "rotate_pixels", "rotate_image"]


def exact_cos_sin(theta_deg: float) -> tuple[float, float]:
    """``(cos theta, sin theta)`` of an angle in degrees, exactly ``(±1|0, 0|±1)`` at the quarter turns."""
    k = quarter_turns(theta_deg)
    if k is not None:
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[k]
    t = np.radians(float(theta_deg))
    return float(np.cos(t)), float(np.sin(t))


def quarter_turns(theta_deg: float) -> int | None:
    """``k`` in 0..3 if ``theta_deg`` is a multiple of 90 degrees (``k * 90`` mod 360), else None.

    The harness's own test, :func:`eqcheck.actions.image.quarter_turns`, on the SO(2) element of
    that angle: the model's data and eqcheck's actions agree on which rotations are exact.
    """
    return _element_quarter_turns(SO2().element(degrees=float(theta_deg)))


def rz_deg(theta_deg: float) -> np.ndarray:
    """``Rz(theta)`` (3, 3) float64, exact at multiples of 90 degrees."""
    c, s = exact_cos_sin(theta_deg)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=np.float64)


def rotate_points(points: np.ndarray, theta_deg: float) -> np.ndarray:
    """Camera-frame points ``(..., 3)`` for an image rotated CCW by ``theta_deg``: ``p @ Rz(-theta).T``.

    Exact at multiples of 90 degrees (in any float dtype: a permutation with sign changes).
    Keeps the dtype of ``points``.
    """
    p = np.asarray(points)
    k = quarter_turns(theta_deg)
    if k is not None:
        x, y = p[..., 0], p[..., 1]
        nx, ny = ((x, y), (y, -x), (-x, -y), (-y, x))[k]
        return np.stack([nx, ny, p[..., 2]], axis=-1).astype(p.dtype, copy=False)
    r = rz_deg(-theta_deg)
    return (p.astype(np.float64) @ r.T).astype(p.dtype if p.dtype.kind == "f" else np.float64)


def rotate_directions(directions: np.ndarray, theta_deg: float) -> np.ndarray:
    """Directions (lights, normals) rotate like points."""
    return rotate_points(directions, theta_deg)


def rotate_pixels(uv: np.ndarray, theta_deg: float, size: int | tuple[int, int]) -> np.ndarray:
    """Pixel coordinates ``(..., 2)`` as ``(u, v)`` after rotating the image CCW by ``theta_deg``."""
    h, w = (size, size) if np.isscalar(size) else size
    uv = np.asarray(uv, dtype=np.float64)
    cu, cv = (w - 1) / 2.0, (h - 1) / 2.0
    x, y = uv[..., 0] - cu, uv[..., 1] - cv
    c, s = exact_cos_sin(theta_deg)
    return np.stack([c * x + s * y + cu, -s * x + c * y + cv], axis=-1)


def rotate_image(image: np.ndarray, theta_deg: float, channels_last: bool = False,
                 order: int = 1, fill: float = 0.0) -> np.ndarray:
    """Rotate an image counter-clockwise on screen by ``theta_deg`` about its centre.

    ``image``: ``(..., H, W)`` (channels first, e.g. ``(3, H, W)``) or, with ``channels_last``,
    ``(H, W, C)``. Multiples of 90 degrees use ``np.rot90`` (exact); other angles resample with
    ``scipy.ndimage.map_coordinates`` (``order`` 0 nearest, 1 bilinear, 3 bicubic), ``fill``
    outside the source image.
    """
    img = np.asarray(image)
    axes = (0, 1) if channels_last else (-2, -1)
    k = quarter_turns(theta_deg)
    if k is not None:
        return np.ascontiguousarray(np.rot90(img, k, axes=axes))
    from scipy.ndimage import map_coordinates

    h, w = img.shape[axes[0]], img.shape[axes[1]]
    if h != w:
        raise ValueError(f"interpolated rotation needs a square image, got {h}x{w}")
    c, s = exact_cos_sin(theta_deg)
    cen = (h - 1) / 2.0
    rows, cols = np.meshgrid(np.arange(h, dtype=np.float64) - cen, np.arange(w, dtype=np.float64) - cen, indexing="ij")
    # destination offset (x, y) = (col, row) came from the source offset Rz(-theta)^-1 (x, y)
    src_x = c * cols - s * rows
    src_y = s * cols + c * rows
    coords = np.stack([src_y + cen, src_x + cen])
    moved = np.moveaxis(img, axes, (-2, -1)) if not channels_last else np.moveaxis(img, (0, 1), (-2, -1))
    flat = moved.reshape(-1, h, w).astype(np.float64)
    out = np.stack([map_coordinates(ch, coords, order=order, mode="constant", cval=fill) for ch in flat])
    out = out.reshape(moved.shape)
    out = np.moveaxis(out, (-2, -1), axes) if not channels_last else np.moveaxis(out, (-2, -1), (0, 1))
    return out.astype(img.dtype if img.dtype.kind == "f" else np.float64)
