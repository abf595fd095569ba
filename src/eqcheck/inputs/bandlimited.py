r"""Band-limited random fields sampled on a rotated grid: an input whose rotated copy is exact.

A field is a continuous function on the plane, supported inside the image's inscribed disc,

.. math::

    x_c(p) = w(|p|) \Big( b_c + \sum_m a_{cm} \cos(2\pi\, k_m \cdot p + \varphi_{cm}) \Big)
    \quad (\text{kind} = \texttt{"fourier"}), \qquad
    x_c(p) = \sum_m a_{cm}\, e^{-|p - q_m|^2 / 2 s_m^2} \quad (\texttt{"blobs"}),

with ``p`` in units of the image's half side (``p = (column - c, c - row) / (S / 2)``, y up,
``c = (S - 1) / 2``), wave vectors ``min_bandwidth <= |k_m| <= bandwidth`` (cycles per half side;
an annulus when ``min_bandwidth > 0``) and a smooth
radial window ``w`` that is 1 inside ``0.5 R`` and 0 outside ``R`` (``R = radius``). Rendering
the element ``g`` of angle ``theta`` *samples* the rotated field,

.. math::   (g . x)(p) = x(R(-\theta)\, p),

at the pixel centres: nothing is interpolated, so ``render(g, S)`` is ``g`` applied to the
continuous field exactly, for every angle. At multiples of 90 degrees the pixel centres map onto
each other and ``render(g, S)`` equals ``torch.rot90(render(e, S), k)`` to rounding; that is
the test that the convention matches :class:`~eqcheck.actions.ImageRotation` (counter-clockwise on
screen).

The bandwidth in cycles per pixel at size ``S`` is ``bandwidth / (S / 2)``
(:meth:`BandLimitedField.cycles_per_pixel`); :meth:`BandLimitedField.at_pixel_bandwidth` builds a
field from a cycles-per-pixel figure at one size.

>>> import torch
>>> from eqcheck.groups import C
>>> f = BandLimitedField(channels=1, bandwidth=3.0, seed=0)
>>> x, x90 = f.render(None, 9), f.render(C(4).element(index=1), 9)
>>> bool(torch.allclose(x90, torch.rot90(x, 1, dims=(-2, -1)), atol=1e-12))
True
"""

from __future__ import annotations

import math

import torch

from eqcheck.errors import InvalidArgument, check_one_of
from eqcheck.groups import Element

__all__ = ["BandLimitedField", "KINDS", "pixel_coordinates"]

KINDS = ("fourier", "blobs")


def pixel_coordinates(size: int, radians: float = 0.0, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """``(S, S, 2)`` coordinates ``R(-theta) p`` of the pixel centres, ``p`` in half-side units (y up).

    Row ``i``, column ``j`` has ``p = ((j - c) / h, (c - i) / h)`` with ``c = (S - 1) / 2``, ``h = S / 2``.
    """
    if not isinstance(size, int) or size < 1:
        raise InvalidArgument(f"size must be a positive int (pixels), got {size!r}")
    c, h = (size - 1) / 2, size / 2
    t = torch.arange(size, dtype=torch.float64)
    i, j = torch.meshgrid(t, t, indexing="ij")
    x, y = (j - c) / h, (c - i) / h
    ct, st = math.cos(radians), math.sin(radians)
    # R(-theta) p = (c x + s y, -s x + c y)
    return torch.stack((ct * x + st * y, -st * x + ct * y), dim=-1).to(dtype)


def _window(r: torch.Tensor, radius: float) -> torch.Tensor:
    # 1 for r <= radius/2, 0 for r >= radius, a C^2 smoothstep between.
    t = ((r - 0.5 * radius) / (0.5 * radius)).clamp(0, 1)
    return 1 - t * t * t * (10 - 15 * t + 6 * t * t)


class BandLimitedField:
    """A random continuous field of ``channels`` channels (``batch`` independent draws), see the module doc.

    **Arguments:**

    - ``channels``: channels per image (3 for RGB); ``batch``: independent fields.
    - ``bandwidth``: the largest spatial frequency, cycles per half side (``"fourier"``); for
      ``"blobs"`` the Gaussian widths are ``s >= 1 / (2 pi bandwidth)``, which puts all but
      ``e^-2`` of the spectrum's amplitude below ``bandwidth``.
    - ``min_bandwidth`` (``"fourier"`` only): the smallest ``|k|``, cycles per half side (default 0:
      the whole disc). An annulus with ``offset=0`` puts all of the field's energy at the scale a
      test probes (e.g. where a filter's fourth-order anisotropy is of order one).
    - ``modes``: Fourier modes (or blobs) per field. ``radius``: the support, as a fraction of
      the half side (``<= 1``: inside the inscribed disc, so rotation never leaves the image).
    - ``kind``: ``"fourier"`` (default) or ``"blobs"``. ``seed``: the draw.
    - ``offset``, ``scale``: values ``offset + scale * field`` (default roughly in [0, 1]).
    """

    def __init__(self, channels: int = 3, bandwidth: float = 4.0, *, modes: int = 16, batch: int = 1,
                 radius: float = 0.95, kind: str = "fourier", seed: int = 0, offset: float = 0.5,
                 scale: float = 0.5, min_bandwidth: float = 0.0) -> None:
        for name, v in (("channels", channels), ("modes", modes), ("batch", batch)):
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise InvalidArgument(f"{name} must be a positive int, got {name}={v!r}")
        if not (isinstance(bandwidth, (int, float)) and math.isfinite(bandwidth) and bandwidth > 0):
            raise InvalidArgument(f"bandwidth must be a positive number of cycles per half side, got {bandwidth!r}")
        if not (isinstance(radius, (int, float)) and 0 < radius <= 1):
            raise InvalidArgument(
                f"radius must be in (0, 1] (a fraction of the half side; > 1 would leave the inscribed "
                f"disc and be cut by the image border when rotated), got {radius!r}"
            )
        if not (isinstance(min_bandwidth, (int, float)) and 0 <= min_bandwidth < bandwidth):
            raise InvalidArgument(
                f"min_bandwidth must be a number in [0, bandwidth) = [0, {bandwidth!r}) cycles per half side, "
                f"got {min_bandwidth!r}")
        self.kind = check_one_of(kind, KINDS, "kind")
        if min_bandwidth and self.kind != "fourier":
            raise InvalidArgument(f"min_bandwidth applies to kind='fourier' only (the blobs have no annulus), got kind={kind!r}")
        self.min_bandwidth = float(min_bandwidth)
        self.channels, self.bandwidth, self.modes, self.batch = channels, float(bandwidth), modes, batch
        self.radius, self.seed, self.offset, self.scale = float(radius), seed, float(offset), float(scale)
        g = torch.Generator().manual_seed(int(seed))
        n = (batch, modes)
        if self.kind == "fourier":
            # wave vectors uniform in the disc |k| <= bandwidth (cycles per half side)
            u = torch.rand(n, generator=g, dtype=torch.float64)
            lo = self.min_bandwidth  # uniform in the annulus lo <= |k| <= bandwidth (the disc when lo = 0)
            rad = bandwidth * u.sqrt() if lo == 0 else (lo * lo + (bandwidth * bandwidth - lo * lo) * u).sqrt()
            ang = 2 * math.pi * torch.rand(n, generator=g, dtype=torch.float64)
            self._k = torch.stack((rad * ang.cos(), rad * ang.sin()), dim=-1)  # (B, M, 2)
            self._amp = torch.randn(batch, channels, modes, generator=g, dtype=torch.float64) / math.sqrt(modes)
            self._phase = 2 * math.pi * torch.rand(batch, channels, modes, generator=g, dtype=torch.float64)
        else:
            smin = 1 / (2 * math.pi * bandwidth)
            r = 0.55 * radius * torch.rand(n, generator=g, dtype=torch.float64).sqrt()
            ang = 2 * math.pi * torch.rand(n, generator=g, dtype=torch.float64)
            self._centres = torch.stack((r * ang.cos(), r * ang.sin()), dim=-1)
            self._width = smin * (1 + 2 * torch.rand(n, generator=g, dtype=torch.float64))
            self._amp = torch.randn(batch, channels, modes, generator=g, dtype=torch.float64)

    @classmethod
    def at_pixel_bandwidth(cls, kmax: float, size: int, *, kmin: float = 0.0, **kwargs) -> "BandLimitedField":
        """The field whose wave numbers lie in ``[kmin, kmax]`` cycles per pixel at ``size`` pixels."""
        return cls(bandwidth=float(kmax) * size / 2, min_bandwidth=float(kmin) * size / 2, **kwargs)

    def cycles_per_pixel(self, size: int) -> float:
        """The bandwidth in cycles per pixel when rendered at ``size`` pixels."""
        return self.bandwidth / (size / 2)

    def evaluate(self, p: torch.Tensor) -> torch.Tensor:
        """The field at points ``p (..., 2)`` (half-side units, y up): ``(B, C, ...)`` float64."""
        p = p.to(torch.float64)
        if self.kind == "fourier":
            arg = 2 * math.pi * torch.einsum("...d,bmd->b...m", p, self._k)  # (B, ..., M)
            arg = arg.unsqueeze(1) + self._phase.reshape(self.batch, self.channels, *([1] * (p.dim() - 1)), self.modes)
            amp = self._amp.reshape(self.batch, self.channels, *([1] * (p.dim() - 1)), self.modes)
            val = (amp * torch.cos(arg)).sum(-1)
            val = val * _window(p.norm(dim=-1), self.radius)
        else:
            d2 = ((p[None, ..., None, :] - self._centres.reshape(self.batch, *([1] * (p.dim() - 1)), self.modes, 2)) ** 2).sum(-1)
            w = self._width.reshape(self.batch, *([1] * (p.dim() - 1)), self.modes)
            bumps = torch.exp(-d2 / (2 * w * w))  # (B, ..., M)
            amp = self._amp.reshape(self.batch, self.channels, *([1] * (p.dim() - 1)), self.modes)
            val = (amp * bumps.unsqueeze(1)).sum(-1) * _window(p.norm(dim=-1), self.radius)
        return self.scale * val + self.offset * _window(p.norm(dim=-1), self.radius)

    def render(self, g: Element | None, size: int, dtype: torch.dtype = torch.float64) -> torch.Tensor:
        """``g . x`` sampled at the pixel centres of an ``S x S`` grid: ``(batch, channels, S, S)``.

        ``g``: an element of C_N or SO(2) (``None``: the identity). The disc of radius ``radius``
        carries the field; outside it the image is 0 (the offset is windowed too).
        """
        radians = 0.0 if g is None else float(g.radians)
        return self.evaluate(pixel_coordinates(size, radians)).to(dtype)

    def __call__(self, g: Element | None, size: int, dtype: torch.dtype = torch.float64) -> torch.Tensor:
        return self.render(g, size, dtype)

    def __repr__(self) -> str:
        band = f"{self.min_bandwidth:g}-{self.bandwidth:g}" if self.min_bandwidth else f"{self.bandwidth:g}"
        return (f"BandLimitedField({self.kind}, channels={self.channels}, bandwidth={band} "
                f"cycles/half side, modes={self.modes}, batch={self.batch}, seed={self.seed})")
