r"""A predicted mesh drawn over its input image, through the z-buffer rasteriser, at a bounded size.

``overlay_image(image, V, F)``: ``image (S, S, 3) uint8``, ``V (N, 3)`` root-relative camera-frame
mm. The mesh's centroid is placed on the optical axis at ``centroid_depth_mm`` and seen by the
centred camera ``f = fx_over_width * S``; each visible triangle (the nearest one at each pixel,
:func:`eqhand.render.rasterize`) gets the grey level ``60 + 180 |cos|`` of the angle between its
normal and the view ray, tinted skin-like, and is blended over the image with opacity ``alpha``.
Edges are antialiased by rasterising at ``supersample`` times the size and block-averaging
(:func:`eqhand.render.block_mean`). Because the camera is centred with ``fx = fy`` and the
rasteriser and the block mean commute exactly with quarter turns,

.. math:: \mathrm{overlay}(\mathrm{rot90}(I, k), V R_z(-k \cdot 90^\circ)^T) = \mathrm{rot90}(\mathrm{overlay}(I, V), k)

holds bit for bit (docs/CONVENTIONS.md: the image turned counter-clockwise by theta <=> camera
points by ``Rz(-theta)``).

Work and memory are bounded whatever the input: :func:`overlay_size` caps the drawing at
:data:`MAX_OVERLAY_PX` pixels a side and the supersampled raster at the same cap.
"""

from __future__ import annotations

import numpy as np

from .camera import intrinsics
from .rasterizer import rasterize
from .scene import block_mean

__all__ = ["MAX_OVERLAY_PX", "MIN_OVERLAY_PX", "DEFAULT_CAMERA", "overlay_size", "overlay_image"]

#: The largest overlay side in pixels (a larger input is shown reduced to this).
MAX_OVERLAY_PX = 1024
#: The smallest overlay side (a smaller input, e.g. a 64 px training image, is shown enlarged).
MIN_OVERLAY_PX = 256
#: The overlay camera when a checkpoint records none.
DEFAULT_CAMERA = {"fx_over_width": 1.2, "centroid_depth_mm": 400.0}


def overlay_size(side: int, max_px: int = MAX_OVERLAY_PX) -> int:
    """The side the overlay of a ``side x side`` image is drawn at: within [256, ``max_px``]."""
    return int(min(max(int(side), MIN_OVERLAY_PX), max_px))


def overlay_image(image: np.ndarray, vertices: np.ndarray, faces: np.ndarray, camera: dict | None = None,
                  alpha: float = 0.6, supersample: int | None = None) -> np.ndarray:
    """The mesh over ``image (S, S, 3) uint8``; returns ``(S, S, 3) uint8`` (see the module docstring).

    ``supersample`` defaults to the largest factor keeping the raster within ``MAX_OVERLAY_PX``.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] != img.shape[1]:
        raise ValueError(f"overlay_image needs a square (S, S, 3) image, got shape {img.shape}")
    size = img.shape[0]
    ss = max(1, MAX_OVERLAY_PX // size) if supersample is None else max(1, int(supersample))
    cam = {**DEFAULT_CAMERA, **(camera or {})}
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    v = v - v.mean(0) + np.array([0.0, 0.0, float(cam["centroid_depth_mm"])])
    big = size * ss
    frags = rasterize(v, f, intrinsics(float(cam["fx_over_width"]) * big, big), big)
    tri = v[f]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    view = -tri.mean(1)
    cos = np.abs((normal * view).sum(1)) / (np.linalg.norm(normal, axis=1) * np.linalg.norm(view, axis=1) + 1e-12)
    grey = 60.0 + 180.0 * cos
    tint = np.stack([grey, 0.8 * grey, 0.65 * grey], axis=1)  # (F, 3)
    mask = frags.mask
    colour = np.zeros((big, big, 3), dtype=np.float64)
    colour[mask] = tint[frags.face[mask]]
    cover = mask.astype(np.float64)
    if ss > 1:  # premultiplied colour and coverage, block-averaged: antialiased edges
        colour, cover = block_mean(colour * cover[..., None], ss), block_mean(cover, ss)
    else:
        colour = colour * cover[..., None]
    a = float(alpha) * cover[..., None]
    out = img.astype(np.float64) * (1.0 - a) + float(alpha) * colour
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)
