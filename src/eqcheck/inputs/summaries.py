r"""Output summaries that transform exactly: angular moments of a feature field.

A spatial field ``F`` on an ``n x n`` grid (``(B, C, n, n)``) that transforms as
``(g . F)(p) = rho(g) F(R(-theta) p)`` cannot be rotated by 45 degrees without interpolating it.
Its **angular moment of order** ``m``,

.. math::

    M_m(F) = \sum_p w(|p|) \Big(\frac{x - i y}{R}\Big)^m F(p) \in \mathbb{C}^C ,

(``p = (x, y)`` the pixel centre, y up, ``R`` the grid's half side, ``w`` a smooth radial
window vanishing at ``R``) needs no interpolation: substituting ``q = R(-theta) p``,
``(x - i y)(R(theta) q) = e^{-i theta} (x - i y)(q)``, so

.. math::  M_m(g . F) = e^{-i m \theta}\, \rho(g)\, M_m(F)

up to the error of the sum as a quadrature of the integral (the grid is not rotation invariant),
which shrinks as the field gets smoother relative to the grid. ``m = 0`` is the (windowed) spatial
mean: it washes out the orientation signal, so it separates broken models from correct ones
poorly; ``m = 1`` keeps it (measured in ``properties/test_encoder.py``).

**Band-pass moments.** The weight above is smooth (about one cycle per grid), so ``M_m`` is a
low-pass functional: it sees the output's coarse structure only. A defect that lives at a finer
scale (a linear filter whose anisotropy is of fourth order in ``|k| r``: docs/MUTANTS.md) changes
the output at the scale ``k ~ 1 / (2 r)`` and ``M_m`` averages it away. With ``frequency=f``
(cycles per pixel of the field) the weight is multiplied by the radial wave ``cos(2 pi f |p|)``
(``|p|`` in pixels): still ``e^{-i m theta}`` under rotation (a radial factor), but tuned to the
output's structure at ``f``. Keep ``f`` well below the grid's Nyquist frequency 0.5 (the sum is a
quadrature of an oscillating weight).

>>> import torch
>>> F = torch.randn(2, 8, 6, 6)
>>> angular_moment(F, order=1).shape
torch.Size([2, 8])
"""

from __future__ import annotations

import math

import torch

from eqcheck.errors import InvalidArgument

__all__ = ["angular_moment", "moment_weights", "expected_moment", "relative_error"]


def moment_weights(n: int, order: int = 1, *, dtype: torch.dtype = torch.float64,
                   frequency: float | None = None) -> torch.Tensor:
    """The complex ``(n, n)`` weights ``w(|p|) ((x - i y) / R)^m`` of :func:`angular_moment`, times
    ``cos(2 pi f |p|)`` (``|p|`` in pixels) when ``frequency=f`` is given (band-pass, module docstring)."""
    if not isinstance(n, int) or n < 1:
        raise InvalidArgument(f"the grid side must be a positive int, got {n!r}")
    if not isinstance(order, int) or order < 0:
        raise InvalidArgument(f"order must be an int >= 0, got {order!r}")
    if frequency is not None and not (isinstance(frequency, (int, float)) and 0 < frequency < 0.5):
        raise InvalidArgument(
            f"frequency must be a number of cycles per pixel in (0, 0.5) (below the grid's Nyquist frequency), "
            f"got {frequency!r}")
    c, R = (n - 1) / 2, n / 2
    t = torch.arange(n, dtype=torch.float64)
    i, j = torch.meshgrid(t, t, indexing="ij")
    x, y = (j - c) / R, (c - i) / R
    r = torch.sqrt(x * x + y * y)
    w = torch.cos(0.5 * math.pi * r.clamp(max=1.0)) ** 2  # smooth, 0 at the edge of the disc
    z = torch.complex(x, -y) ** order
    if frequency is not None:
        w = w * torch.cos(2 * math.pi * float(frequency) * r * R)  # r * R: the radius in pixels
    ctype = torch.complex128 if dtype == torch.float64 else torch.complex64
    return (w * z).to(ctype)


def angular_moment(F: torch.Tensor, order: int = 1, frequency: float | None = None) -> torch.Tensor:
    """``M_m(F)``: ``(B, C, n, n)`` real field -> ``(B, C)`` complex moments (module docstring;
    ``frequency``: the band-pass weight, cycles per pixel)."""
    F = getattr(F, "tensor", F)  # an escnn GeometricTensor
    if not isinstance(F, torch.Tensor) or F.dim() != 4 or F.shape[-1] != F.shape[-2]:
        raise InvalidArgument(
            f"angular_moment expects a square feature field (B, C, n, n), got "
            f"{tuple(F.shape) if isinstance(F, torch.Tensor) else type(F).__name__}"
        )
    w = moment_weights(F.shape[-1], order, dtype=F.dtype, frequency=frequency).to(F.device)
    return torch.einsum("bchw,hw->bc", F.to(w.dtype), w)


def expected_moment(moment: torch.Tensor, fibre: torch.Tensor, radians: float, order: int = 1) -> torch.Tensor:
    """``e^{-i m theta} rho(g) M``: the moment of ``g . F`` from the moment of ``F``."""
    rho = fibre.to(moment.dtype).to(moment.device)
    phase = complex(math.cos(order * radians), -math.sin(order * radians))
    return phase * torch.einsum("ij,bj->bi", rho, moment)


def relative_error(a: torch.Tensor, b: torch.Tensor) -> float:
    """``||a - b|| / ||b||`` (Frobenius, complex allowed), as a float."""
    den = float(torch.linalg.vector_norm(b))
    return float(torch.linalg.vector_norm(a - b)) / den if den > 0 else float("inf")
