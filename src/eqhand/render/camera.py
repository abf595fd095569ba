"""The pinhole camera: ``fx = fy``, principal point at the image centre.

Camera frame x right, y down, z forward, millimetres (docs/CONVENTIONS.md). A point ``(x, y, z)``
projects to the pixel

.. math:: u = f x / z + c, \\qquad v = f y / z + c, \\qquad c = (S - 1) / 2,

in pixel-centre coordinates (pixel ``(row i, column j)`` has its centre at ``u = j, v = i``) of a
square ``S x S`` image. Because the principal point is the rotation centre of the pixel grid and
``fx = fy``, rotating the scene about the optical axis by ``Rz(-theta)`` rotates the projected
points about the image centre counter-clockwise on screen by ``theta``.

:meth:`PinholeCamera.downsampled` gives the camera of an image reduced by exact ``k x k`` block
averaging: ``f -> f / k`` and pixel ``J`` of the small image covers pixels ``kJ .. kJ + k - 1`` of
the large one, so ``u_small = (u_large - (k - 1) / 2) / k`` and the centre stays the centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ..errors import UsageError


@dataclass(frozen=True)
class PinholeCamera:
    """A square pinhole camera of ``size x size`` pixels and focal length ``focal`` (pixels)."""

    size: int
    focal: float

    def __post_init__(self) -> None:
        if int(self.size) != self.size or self.size < 2:
            raise UsageError(f"camera size must be an integer >= 2 pixels, got {self.size}")
        if not (np.isfinite(self.focal) and self.focal > 0):
            raise UsageError(f"camera focal length must be a positive number of pixels, got {self.focal}")

    @classmethod
    def from_fov(cls, size: int, fov_deg: float) -> "PinholeCamera":
        """Camera whose full horizontal field of view is ``fov_deg`` degrees."""
        if not 1.0 <= fov_deg <= 170.0:
            raise UsageError(f"field of view must be in [1, 170] degrees, got {fov_deg}")
        return cls(int(size), float(0.5 * size / np.tan(np.radians(fov_deg) / 2)))

    @property
    def centre(self) -> float:
        """The principal point coordinate ``(size - 1) / 2`` (same for u and v)."""
        return (self.size - 1) / 2.0

    @property
    def K(self) -> np.ndarray:
        """Intrinsics ``(3, 3)`` float64."""
        return intrinsics(self.focal, self.size)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates ``(..., 2)`` as ``(u, v)`` of camera-frame points ``(..., 3)``."""
        return self.project_centred(points) + self.centre

    def project_centred(self, points: np.ndarray) -> np.ndarray:
        """``(f x / z, f y / z)``: pixel offsets from the image centre, ``(..., 2)``."""
        p = np.asarray(points, dtype=np.float64)
        if p.shape[-1] != 3:
            raise ValueError(f"points must have a trailing axis of 3 (x, y, z), got shape {p.shape}")
        z = p[..., 2]
        return np.stack([(self.focal * p[..., 0]) / z, (self.focal * p[..., 1]) / z], axis=-1)

    def downsampled(self, factor: int) -> "PinholeCamera":
        """The camera of the image reduced by ``factor x factor`` block averaging."""
        if int(factor) != factor or factor < 1 or self.size % factor:
            raise ValueError(
                f"downsampling factor must be a positive integer dividing the size {self.size}, got {factor}"
            )
        return PinholeCamera(self.size // int(factor), self.focal / factor)

    def upsampled(self, factor: int) -> "PinholeCamera":
        """The camera of a ``factor`` times larger image (the inverse of :meth:`downsampled`)."""
        return PinholeCamera(self.size * int(factor), self.focal * factor)


def intrinsics(focal: float, size: int) -> np.ndarray:
    """``K = [[f, 0, c], [0, f, c], [0, 0, 1]]`` with ``c = (size - 1) / 2``."""
    c = (size - 1) / 2.0
    return np.array([[focal, 0.0, c], [0.0, focal, c], [0.0, 0.0, 1.0]], dtype=np.float64)


def downsample_intrinsics(K: np.ndarray, factor: int) -> np.ndarray:
    """Intrinsics after ``factor x factor`` block averaging: ``f/k``, ``c -> (c - (k-1)/2) / k``.

    Works for any ``K (..., 3, 3)`` (also with an off-centre principal point).
    """
    K = np.array(K, dtype=np.float64, copy=True)
    k = float(factor)
    K[..., 0, 0] /= k
    K[..., 1, 1] /= k
    K[..., 0, 1] /= k
    K[..., 0, 2] = (K[..., 0, 2] - (k - 1) / 2) / k
    K[..., 1, 2] = (K[..., 1, 2] - (k - 1) / 2) / k
    return K


def downsample_pixels(uv: np.ndarray, factor: int) -> np.ndarray:
    """Pixel coordinates ``(..., 2)`` after block averaging by ``factor``."""
    return (np.asarray(uv, dtype=np.float64) - (factor - 1) / 2.0) / factor


def project_with_K(points: np.ndarray, K: np.ndarray) -> np.ndarray:
    """``(u, v)`` ``(..., 2)`` of camera-frame points ``(..., 3)`` with any intrinsics ``K``."""
    p = np.asarray(points, dtype=np.float64)
    z = p[..., 2]
    u = (K[0, 0] * p[..., 0] + K[0, 1] * p[..., 1]) / z + K[0, 2]
    v = (K[1, 1] * p[..., 1]) / z + K[1, 2]
    return np.stack([u, v], axis=-1)
