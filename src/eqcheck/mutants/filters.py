r"""C4-symmetric, non-isotropic linear filters: mutants exact at the quarter turns, wrong at 45 degrees.

A stencil ``K`` (plus-shaped, square or diamond, radius ``r`` pixels, weights summing to 1) is
mapped onto itself by the quarter turns, so the filter ``m(x) = (1 - a) x + a (K * x)`` (``a`` =
:data:`MIX`, depthwise: the same stencil on every channel, zero padding) commutes with every
rotation by a multiple of 90 degrees about the grid's centre, exactly (a permutation of the taps):

.. math::  m(\mathrm{rot90}(x)) = \mathrm{rot90}(m(x)) .

It is not isotropic. In Fourier space ``m`` multiplies a wave of wave vector ``k`` (cycles per
pixel, angle ``phi``) by ``H(k) = 1 - a + a \sum_d K_d \cos(2 \pi k \cdot d)``. C4 symmetry makes
the second moments ``sum_d K_d d d^T`` a multiple of the identity, so ``H`` is isotropic to
second order in ``|k| r``; the first anisotropic term is of fourth order,
``H(k, phi) - H(k, phi + 45 deg) ~ (2 pi |k| r)^4 cos(4 phi)`` (plus: ``sum d_x^4`` without the
``d_x^2 d_y^2`` term that isotropy needs). So the break at 45 degrees is invisible on smooth
inputs (``|k| r << 1``) and of order one at ``|k| r ~ 0.5 - 0.7`` cycles
(:func:`anisotropy` measures it; docs/MUTANTS.md has the table).

Radii: fixed (:data:`FIXED_RADIUS` pixels, whatever the size) or proportional to the grid
(:data:`RELATIVE` of the side, at least one pixel). On a finer grid the fixed one shrinks in the
continuous image and its 45-degree error falls like a discretisation error; the proportional one
stays the same in the continuous image, so its error does not fall with refinement.

>>> import torch
>>> x = torch.rand(1, 2, 9, 9, dtype=torch.float64)
>>> m = lambda t: anisotropic_filter(t, "plus", 2)
>>> bool(torch.allclose(m(torch.rot90(x, 1, dims=(-2, -1))), torch.rot90(m(x), 1, dims=(-2, -1)), atol=1e-15))
True
"""

from __future__ import annotations

import math

import torch

from eqcheck.errors import InvalidArgument, check_one_of

__all__ = ["SHAPES", "FIXED_RADIUS", "RELATIVE", "MIX", "DIRECT_TAPS", "stencil", "radius_for", "anisotropic_filter",
           "anisotropy"]

SHAPES = ("plus", "square", "diamond")
#: The fixed radius (pixels): twice the radius of the 5x5 kernels of the models here. At 2 pixels
#: a plus-shaped filter is no more anisotropic than the grid's own 5x5 steerable kernels
#: (measured in docs/MUTANTS.md: within 2x of a correct encoder's 45-degree error at every bandwidth).
FIXED_RADIUS = 4
#: The proportional radius, as a fraction of the grid's side.
RELATIVE = 1 / 8
#: The filtered share: ``(1 - MIX) x + MIX (K * x)``, half and half.
MIX = 0.5


def stencil(shape: str, radius: int, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None) -> torch.Tensor:
    """The ``(2r+1, 2r+1)`` stencil of ``shape`` (``plus``: row or column 0; ``square``: all taps;
    ``diamond``: ``|i| + |j| <= r``), weights equal and summing to 1."""
    check_one_of(shape, SHAPES, "shape")
    if not isinstance(radius, int) or isinstance(radius, bool) or radius < 1:
        raise InvalidArgument(f"the stencil radius must be an int >= 1 (pixels), got {radius!r}")
    i = torch.arange(-radius, radius + 1, device=device)
    I, J = torch.meshgrid(i, i, indexing="ij")
    mask = {"plus": (I == 0) | (J == 0), "square": torch.ones_like(I, dtype=torch.bool),
            "diamond": I.abs() + J.abs() <= radius}[shape]
    k = mask.to(dtype)
    return k / k.sum()


def radius_for(scale: str, size: int) -> int:
    """The radius in pixels on a grid of side ``size``: ``scale`` is ``"fixed"`` (:data:`FIXED_RADIUS`)
    or ``"relative"`` (:data:`RELATIVE` of the side, at least 1)."""
    check_one_of(scale, ("fixed", "relative"), "scale")
    return FIXED_RADIUS if scale == "fixed" else max(1, round(RELATIVE * size))


def anisotropic_filter(x: torch.Tensor, shape: str, radius: int, mix: float = MIX) -> torch.Tensor:
    """``(1 - mix) x + mix (K * x)`` on the last two axes of ``x`` (``(..., H, W)``), depthwise, zero padding."""
    if x.dim() < 2:
        raise InvalidArgument(f"an image filter needs (..., H, W), got shape {tuple(x.shape)}")
    k = stencil(shape, radius, x.dtype, x.device)
    flat = x.reshape(-1, 1, *x.shape[-2:])
    if k.numel() <= DIRECT_TAPS:
        y = torch.nn.functional.conv2d(flat, k[None, None], padding=radius)
    else:  # large stencils: a direct convolution would unfold (taps x pixels) values; use the FFT
        y = _fft_filter(flat, k, radius)
    return (1 - mix) * x + mix * y.reshape(x.shape)


#: Stencils with at most this many taps are applied by a direct convolution, larger ones by the FFT.
DIRECT_TAPS = 81


def _fft_filter(flat: torch.Tensor, k: torch.Tensor, r: int) -> torch.Tensor:
    """``conv2d(flat, k, padding=r)`` (zero padding, same size) by the FFT, for ``(N, 1, H, W)``."""
    h, w = flat.shape[-2:]
    size = (h + 2 * r, w + 2 * r)
    spec = torch.fft.rfft2(flat, s=size) * torch.fft.rfft2(torch.flip(k, (0, 1)), s=size)
    full = torch.fft.irfft2(spec, s=size)
    return full[..., r: r + h, r: r + w]  # the linear convolution has h + 2r samples; "same" is its middle


def anisotropy(shape: str, radius: int, k: float, mix: float = MIX) -> float:
    """``|H(k, 0) - H(k, 45 deg)|``: the filter's gain along an axis minus along a diagonal at
    ``k`` cycles per pixel (0 for an isotropic filter; ``~ (2 pi k r)^4`` for small ``k r``)."""
    s = stencil(shape, radius)
    r = radius
    i = torch.arange(-r, r + 1, dtype=torch.float64)
    I, J = torch.meshgrid(i, i, indexing="ij")

    def gain(phi: float) -> float:
        kx, ky = k * math.cos(phi), k * math.sin(phi)
        return 1 - mix + mix * float((s * torch.cos(2 * math.pi * (kx * J + ky * I))).sum())

    return abs(gain(0.0) - gain(math.pi / 4))
