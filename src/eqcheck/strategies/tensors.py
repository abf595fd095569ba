"""Hypothesis strategies for the data groups act on: images, point clouds, escnn fields.

Each draws a seed and fills the tensor from ``torch.Generator(seed)``: they shrink toward seed 0,
the smallest size and the smallest batch, and are cheap for large tensors.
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

__all__ = ["images", "point_clouds", "field_tensors", "DEFAULT_SIZES"]

# Image sizes: odd ones keep the rotation centre on a pixel, even ones on a pixel corner.
DEFAULT_SIZES = (5, 8, 9, 16, 17)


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
    """Square images ``(B, C, S, S)`` with values in ``[low, high]``.

    ``channels``, ``sizes``, ``batch_size``: an int, a sequence (sampled, shrinking toward the
    first) or a strategy; the default sizes mix odd and even (``DEFAULT_SIZES``). ``smooth=True``
    gives band-limited content (a 4x4 random image upsampled bicubically), ``False`` white noise.
    Shrinks toward the first size, the first channel count, batch 1 and seed 0.
    """
    return st.builds(
        lambda b, c, s, seed: _fill((b, c, s, s), seed, dtype, smooth, low, high),
        _ints(batch_size, "batch_size"), _ints(channels, "channels"), _ints(sizes, "sizes"), SEEDS,
    )


def point_clouds(
    n: Any = st.integers(1, 32),
    batch_size: Any = None,
    scale: float = 1.0,
    dtype: torch.dtype = torch.float32,
) -> SearchStrategy[torch.Tensor]:
    """Point sets ``(n, 3)`` (or ``(B, n, 3)`` with ``batch_size``) of standard normals times ``scale``.

    ``n``, ``batch_size``: int, sequence or strategy (``None`` in ``batch_size``: unbatched).
    Shrinks toward fewer points, the first batch choice and seed 0.
    """
    def build(b: int | None, k: int, seed: int) -> torch.Tensor:
        shape = (k, 3) if b is None else (b, k, 3)
        return (scale * torch.randn(shape, generator=_generator(seed), dtype=torch.float64)).to(dtype)

    return st.builds(build, _ints(batch_size, "batch_size", allow_none=True), _ints(n, "n"), SEEDS)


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
