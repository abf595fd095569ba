"""Hypothesis strategies for the data groups act on: images, point clouds, escnn fields.

Each draws a seed and fills the tensor from ``torch.Generator(seed)``: they shrink toward seed 0,
the smallest size and the smallest batch, and are cheap for large tensors.

**Generic by construction.** An input that a group element leaves unchanged (a constant image, a
C4-symmetric one, points that all coincide or lie on one axis) makes that element degenerate: the
check can then confirm only ``f(x) = f(g x)``, and a broken model passes. So:

- every image is mixed with a small asymmetric component, ``(1 - a) x + a (low + (high - low) p)``
  with ``a`` = :data:`ASYMMETRIC_SHARE` and ``p`` a plane tilted unevenly along the rows and the
  columns (no rotation or flip of the square grid maps it to itself), and draws that are still
  within :data:`GENERIC_MIN` of a symmetric image (:func:`image_asymmetry`) are rejected;
- point clouds whose points nearly coincide, or which span fewer than ``min(n, 3)`` directions
  (so that a rotation, or for ``n >= 3`` a reflection, fixes every point), are rejected
  (:func:`cloud_degeneracy`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch
import torch.nn.functional as F
from hypothesis import strategies as st
from hypothesis.strategies import SearchStrategy

from eqcheck.errors import InvalidArgument, check_positive_int
from eqcheck.strategies.element import SEEDS

__all__ = ["images", "point_clouds", "field_tensors", "DEFAULT_SIZES", "image_asymmetry", "cloud_degeneracy",
           "ASYMMETRIC_SHARE", "GENERIC_MIN"]

# Image sizes: odd ones keep the rotation centre on a pixel, even ones on a pixel corner.
DEFAULT_SIZES = (5, 8, 9, 16, 17)
#: The share of the asymmetric plane mixed into every drawn image.
ASYMMETRIC_SHARE = 0.05
#: A drawn input closer than this (relative) to a symmetric or degenerate one is rejected.
GENERIC_MIN = 1e-3


def _d4(x: torch.Tensor) -> list[torch.Tensor]:
    """The seven non-identity rotations and flips of the square grid, applied to ``(..., S, S)``."""
    r = [torch.rot90(x, k, dims=(-2, -1)) for k in (1, 2, 3)]
    f = torch.flip(x, dims=(-1,))
    return r + [f] + [torch.rot90(f, k, dims=(-2, -1)) for k in (1, 2, 3)]


def image_asymmetry(x: torch.Tensor) -> torch.Tensor:
    """``min_T ||T x - x|| / ||x||`` over the seven non-identity grid symmetries ``T`` (quarter
    turns, flips), for each image of ``(B, C, S, S)``: 0 for a constant or symmetric image."""
    flat = x.reshape(x.shape[0], -1)
    norm = flat.norm(dim=1).clamp_min(torch.finfo(x.dtype).tiny)
    gaps = torch.stack([(t.reshape(x.shape[0], -1) - flat).norm(dim=1) for t in _d4(x)], dim=1)
    return gaps.min(dim=1).values / norm


def cloud_degeneracy(x: torch.Tensor) -> torch.Tensor:
    """For each cloud of ``(n, 3)`` or ``(B, n, 3)``: ``min(closest pair / spread, s_k / s_1)``,
    ``s`` the singular values of the points and ``k = min(n, 3)``; 0 when two points coincide or
    the points span fewer directions than they could (so some rotation or reflection fixes them)."""
    pts = x.reshape(-1, *x.shape[-2:]).to(torch.float64)
    n = pts.shape[-2]
    s = torch.linalg.svdvals(pts)  # (B, min(n, 3))
    span = s[:, min(n, 3) - 1] / s[:, 0].clamp_min(1e-300)
    if n < 2:
        return span
    d = torch.cdist(pts, pts) + torch.diag(torch.full((n,), math.inf, dtype=torch.float64))
    spread = pts.norm(dim=-1).amax(dim=-1).clamp_min(1e-300)
    return torch.minimum(span, d.amin(dim=(-2, -1)) / spread)


def _plane(S: int, dtype: torch.dtype) -> torch.Tensor:
    """``(row * S + column) / (S^2 - 1)`` in [0, 1]: a plane tilted by different amounts along the
    rows and the columns, so that no quarter turn or flip of the grid maps it to itself."""
    i = torch.arange(S, dtype=dtype)
    return (i[:, None] * S + i[None, :]) / max(1, S * S - 1)


def _ints(value: Any, name: str, minimum: int = 1, allow_none: bool = False) -> SearchStrategy[Any]:
    def one(v: Any) -> Any:
        return None if (allow_none and v is None) else check_positive_int(v, name, minimum)

    if isinstance(value, SearchStrategy):
        return value
    if value is None and allow_none:
        return st.none()
    if isinstance(value, int) and not isinstance(value, bool):
        return st.just(check_positive_int(value, name, minimum))
    if isinstance(value, Sequence) and not isinstance(value, str) and value:
        return st.sampled_from([one(v) for v in value])
    raise InvalidArgument(f"{name} must be an int, a non-empty sequence of ints or a strategy, got {value!r}")


def _generator(seed: int) -> torch.Generator:
    g = torch.Generator()
    g.manual_seed(seed)
    return g


def _fill(shape: tuple[int, ...], seed: int, dtype: torch.dtype, smooth: bool, low: float, high: float) -> torch.Tensor:
    gen = _generator(seed)
    if smooth and len(shape) >= 2 and shape[-1] > 1:
        lead, S = shape[:-2], shape[-1]
        coarse = torch.rand(math.prod(lead) or 1, 1, 4, 4, generator=gen, dtype=torch.float64)
        fine = F.interpolate(coarse, size=(S, S), mode="bicubic", align_corners=True).clamp(0, 1)
        x = fine.reshape(*shape)
    else:
        x = torch.rand(shape, generator=gen, dtype=torch.float64)
    return (low + (high - low) * x).to(dtype)


def images(
    channels: Any = 3,
    sizes: Any = DEFAULT_SIZES,
    batch_size: Any = 1,
    dtype: torch.dtype = torch.float32,
    smooth: bool = False,
    low: float = 0.0,
    high: float = 1.0,
) -> SearchStrategy[torch.Tensor]:
    """Square images ``(B, C, S, S)`` with values in ``[low, high]``, generic (module docstring:
    a small asymmetric plane mixed in, symmetric draws rejected; sizes >= 2).

    ``channels``, ``sizes``, ``batch_size``: an int, a sequence (sampled, shrinking toward the
    first) or a strategy; the default sizes mix odd and even (``DEFAULT_SIZES``). ``smooth=True``
    gives band-limited content (a 4x4 random image upsampled bicubically), ``False`` white noise.
    Shrinks toward the first size, the first channel count, batch 1 and seed 0.
    """
    if not (isinstance(low, (int, float)) and isinstance(high, (int, float)) and math.isfinite(low)
            and math.isfinite(high) and low < high):
        raise InvalidArgument(
            f"images needs finite low < high (a constant image is invariant under every rotation, so a "
            f"check on it cannot fail), got low={low!r}, high={high!r}")

    def build(b: int, c: int, s: int, seed: int) -> torch.Tensor:
        if s < 2:
            raise InvalidArgument(f"images need a side of at least 2 pixels (a 1x1 image is invariant "
                                  f"under every rotation), got size {s}")
        x = _fill((b, c, s, s), seed, torch.float64, smooth, low, high)
        x = (1 - ASYMMETRIC_SHARE) * x + ASYMMETRIC_SHARE * (low + (high - low) * _plane(s, torch.float64))
        return x.to(dtype)

    return st.builds(
        build, _ints(batch_size, "batch_size"), _ints(channels, "channels"), _ints(sizes, "sizes"), SEEDS,
    ).filter(lambda x: bool((image_asymmetry(x.to(torch.float64)) > GENERIC_MIN).all()))


def point_clouds(
    n: Any = st.integers(3, 32),
    batch_size: Any = None,
    scale: float = 1.0,
    dtype: torch.dtype = torch.float32,
) -> SearchStrategy[torch.Tensor]:
    """Point sets ``(n, 3)`` (or ``(B, n, 3)`` with ``batch_size``) of standard normals times
    ``scale``, generic (module docstring: no two points within ``1e-3`` of the spread of each
    other, spanning ``min(n, 3)`` directions; with ``n < 3`` some rotation still fixes every point,
    so draw at least 3 for SO(3) / O(3) checks).

    ``n``, ``batch_size``: int, sequence or strategy (``None`` in ``batch_size``: unbatched).
    Shrinks toward fewer points, the first batch choice and seed 0.
    """
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise InvalidArgument(f"point_clouds needs a finite scale > 0 (0 puts every point at the origin), got {scale!r}")

    def build(b: int | None, k: int, seed: int) -> torch.Tensor:
        shape = (k, 3) if b is None else (b, k, 3)
        return (scale * torch.randn(shape, generator=_generator(seed), dtype=torch.float64)).to(dtype)

    return st.builds(build, _ints(batch_size, "batch_size", allow_none=True), _ints(n, "n"), SEEDS).filter(
        lambda x: bool((cloud_degeneracy(x) > GENERIC_MIN).all()))


def field_tensors(
    field_type: Any,
    size: Any = DEFAULT_SIZES,
    batch_size: Any = 1,
    dtype: torch.dtype = torch.float32,
    geometric: bool = False,
) -> SearchStrategy[Any]:
    """Random feature maps of an escnn ``FieldType``: ``(B, field_type.size, S, S)`` standard normals
    (``size=None``: ``(B, field_type.size)``); ``geometric=True`` wraps them in a GeometricTensor.

    ``size``, ``batch_size``: int, sequence or strategy (``None`` in ``size``: no spatial axes).
    Shrinks toward the first size, batch 1 and seed 0.
    """
    C_ = getattr(field_type, "size", None)
    if not isinstance(C_, int):
        raise InvalidArgument(f"field_tensors expects an escnn FieldType, got {field_type!r}")
    if geometric and size is None:
        raise InvalidArgument(
            "field_tensors(geometric=True) needs spatial axes (escnn's GeometricTensor of a 2D gspace "
            "is (B, C, H, W)); pass a size, or geometric=False for (B, C) tensors"
        )

    def build(b: int, s: int | None, seed: int) -> Any:
        shape = (b, C_) if s is None else (b, C_, s, s)
        x = torch.randn(shape, generator=_generator(seed), dtype=torch.float64).to(dtype)
        if geometric:
            from escnn.nn import GeometricTensor

            return GeometricTensor(x, field_type)
        return x

    return st.builds(build, _ints(batch_size, "batch_size"), _ints(size, "size", allow_none=True), SEEDS)
