r"""Resizing images by exact block averaging, the one resize that commutes with 90-degree turns.

For an image ``x`` of side ``H = k s`` the ``k x k`` block average ``A`` satisfies

.. math::

    A(\mathrm{rot90}(x, q)) = \mathrm{rot90}(A(x), q) \qquad \text{for every } q,

because a quarter turn maps the aligned blocks onto each other and the average of a block does
not depend on the order of its pixels. On 8-bit pixels the sums are integers, so the identity
holds bit for bit (:func:`block_average_uint8`, what the loaders use); on float batches
(:func:`resize_images`) the summation order changes with the turn, so it holds up to rounding
(measured: 6e-8 on [0, 1] images). Sizes that do not divide fall back to antialiased bilinear
interpolation (symmetric sampling grid: also rotation-commuting up to rounding, but not an average
of whole pixel blocks).

* :func:`block_sums`: integer ``k x k`` sums of an ``(H, W, ...)`` array (pixels or a mask).
* :func:`block_average_uint8`: 8-bit pixels ``(H, W, C)`` -> float32 in [0, 1] ``(s, s, C)``.
* :func:`resize_images`: float batches ``(B, C, H, H)`` -> ``(B, C, s, s)`` (``avg_pool2d`` when
  ``s`` divides ``H``).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from .errors import DataError

__all__ = ["SizeNotDivisible", "block_factor", "block_sums", "block_average_uint8", "resize_images"]


class SizeNotDivisible(DataError):
    """The wanted size does not divide the stored size, so exact block averaging is impossible."""


def block_factor(stored: int, size: int, what: str = "the stored image size") -> int:
    """``k = stored / size`` when ``size`` divides ``stored``, else :class:`SizeNotDivisible`."""
    if int(size) != size or size < 1 or stored % int(size):
        raise SizeNotDivisible(f"size={size} must divide {what} ({stored}) for exact block averaging; "
                               f"valid sizes are the divisors of {stored}, e.g. {stored // 4} or {stored // 2}")
    return stored // int(size)


def block_sums(array: np.ndarray, size: int) -> np.ndarray:
    """The int64 sums over the ``k x k`` blocks of ``array (H, W, ...)``, ``k = H / size``.

    Summed with an int64 accumulator, never an int64 copy of the whole array (8x the bytes of a
    uint8 image: 1.5 GB for an 8000 px photo)."""
    k = block_factor(array.shape[0], size)
    return array.reshape(size, k, size, k, *array.shape[2:]).sum(axis=(1, 3), dtype=np.int64)


def block_average_uint8(pixels: np.ndarray, size: int) -> np.ndarray:
    """8-bit pixels ``(H, W, C)`` block-averaged to ``(size, size, C)`` float32 in [0, 1] (exact sums)."""
    if pixels.dtype != np.uint8:
        raise DataError(f"downsampling expects uint8 images, got {pixels.dtype}")
    k = pixels.shape[0] // int(size)
    return (block_sums(pixels, size) / float(k * k * 255)).astype(np.float32)


def resize_images(images: torch.Tensor, size: int) -> torch.Tensor:
    """Resize ``(B, 3, H, W)`` to ``(B, 3, size, size)``.

    When ``H`` is a multiple of ``size`` this is area averaging (``avg_pool2d`` with kernel
    ``H / size``), which commutes with 90-degree rotations up to rounding; otherwise antialiased bilinear.
    """
    if images.ndim != 4 or images.shape[-1] != images.shape[-2]:
        raise ValueError(f"resize_images: expected square images (B, 3, H, H), got {tuple(images.shape)}")
    h = images.shape[-1]
    if h == size:
        return images
    if h > size and h % size == 0:
        return F.avg_pool2d(images, kernel_size=h // size)
    return F.interpolate(images, size=(size, size), mode="bilinear", align_corners=False, antialias=h > size)
