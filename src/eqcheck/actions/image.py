"""Rotation of images about their centre, on the pixel grid: :class:`ImageRotation`.

Convention (docs/CONVENTIONS.md): an image is ``(..., C, H, W)`` with ``H == W``; the element of
angle ``theta`` turns the content **counter-clockwise on screen** about the centre
``((H-1)/2, (W-1)/2)``, as escnn's ``GeometricTensor.transform`` and ``torch.rot90`` do:

.. math::  (g_\\theta . x)(p) = x(R(-\\theta)\\, p)   \\quad\\text{(p in a y-up frame at the centre)},
           \\qquad g_{90^\\circ} . x = \\mathrm{rot90}(x, 1, \\mathrm{dims}=(-2, -1)).

Multiples of 90 degrees are exact index permutations (``torch.rot90``), for odd and even sizes.
Other angles resample with ``torch.nn.functional.grid_sample`` (``interpolation`` =
``"bilinear"``, ``"nearest"`` or ``"bicubic"``, zeros outside the image) and are approximate:
``is_exact(g)`` is False for them.

With ``mask="circle"`` the action works on images restricted to the inscribed disc
(pixel centres at distance ``<= S/2`` from the centre, ``S = H = W``): ``g.x = M (R_g (M x))``,
where ``M`` zeroes the pixels outside the disc. The disc is invariant under the 90-degree
permutations, so exact elements still compose exactly; :meth:`ImageRotation.mask` is ``M``, to be
applied to the other side of a comparison.

>>> import torch
>>> from eqcheck.groups import C
>>> act = ImageRotation(C(8))
>>> x = torch.arange(9.0).reshape(1, 1, 3, 3)
>>> torch.equal(act(C(8).element(index=2), x), torch.rot90(x, 1, dims=(-2, -1)))
True
>>> act.is_exact(C(8).element(index=1)), act.is_exact(C(8).element(index=2))
(False, True)
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from eqcheck.actions.base import Action
from eqcheck.actions.cache import LRU
from eqcheck.errors import InvalidArgument, ShapeMismatch, check_ndim_at_least, check_one_of
from eqcheck.groups import CyclicGroup, Element, Group, SO2Group

__all__ = ["ImageRotation", "quarter_turns", "disc_mask"]

INTERPOLATIONS = ("bilinear", "nearest", "bicubic")
MASKS = ("circle", None)
# An SO(2) angle within this many radians of a multiple of 90 degrees acts by rot90.
QUARTER_ATOL = 1e-12
_CACHE_SIZE = 64


def quarter_turns(g: Element) -> int | None:
    """``k`` in ``0..3`` when ``g`` is a rotation by ``k * 90`` degrees, else ``None``."""
    if isinstance(g.group, CyclicGroup):
        N = g.group.N
        return (4 * g.index) // N if (4 * g.index) % N == 0 else None
    r = g.radians
    if r is None:
        return None
    k = round(r / (math.pi / 2))
    return k % 4 if abs(r - k * math.pi / 2) <= QUARTER_ATOL else None


def disc_mask(size: int, device: torch.device | str | None = None) -> torch.Tensor:
    """The bool ``(size, size)`` mask of pixel centres within ``size / 2`` of the image centre."""
    c = (size - 1) / 2
    coords = torch.arange(size, dtype=torch.float64) - c
    d2 = coords[:, None] ** 2 + coords[None, :] ** 2
    return (d2 <= (size / 2) ** 2 + 1e-9).to(device)


class ImageRotation(Action):
    """C_N or SO(2) rotating images ``(..., C, H, W)`` (``H == W``) counter-clockwise on screen.

    **Arguments:**

    - ``group``: ``C(N)`` or ``SO2()`` (elements of subgroups are accepted by embedding).
    - ``interpolation``: ``"bilinear"`` (default), ``"nearest"`` or ``"bicubic"``, for the
      elements that are not multiples of 90 degrees.
    - ``mask``: ``None`` (default) or ``"circle"``: restrict to the inscribed disc (see module doc).
    """

    always_exact = False

    def __init__(self, group: Group, interpolation: str = "bilinear", mask: str | None = None):
        super().__init__(group)
        if not isinstance(group, (CyclicGroup, SO2Group)):
            raise InvalidArgument(
                f"ImageRotation rotates images in the plane: group must be C(N) or SO2(), got {group.name}"
            )
        self.interpolation = check_one_of(interpolation, INTERPOLATIONS, "interpolation")
        self.mask_kind = check_one_of(mask, MASKS, "mask")
        self.name = f"ImageRotation({group.name}, {interpolation}" + (", circle mask)" if mask else ")")
        self._grids = LRU(_CACHE_SIZE)
        self._masks: dict = {}

    def is_exact(self, g: Element) -> bool:
        """True for rotations by multiples of 90 degrees (pixel permutations)."""
        return quarter_turns(self.group.coerce(g)) is not None

    def validate(self, x: object) -> None:
        if not isinstance(x, torch.Tensor):
            raise InvalidArgument(
                f"{self.name}: expected an image tensor of shape (..., C, H, W), got {type(x).__name__}"
            )
        check_ndim_at_least(x.shape, 2, self.name, "(..., C, H, W)")
        H, W = x.shape[-2], x.shape[-1]
        if H != W:
            raise ShapeMismatch(
                f"{self.name}: expected a square image (H == W) to rotate about its centre, got "
                f"H={H}, W={W} (shape {tuple(x.shape)}); crop or pad to a square first"
            )

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        k = quarter_turns(g)
        xm = self.mask(x)
        if k is not None:
            y = torch.rot90(xm, k, dims=(-2, -1)) if k else xm.clone()
            return y  # the disc is invariant under rot90: no second mask needed
        return self.mask(self.interpolate(g, xm))

    def interpolate(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        """``x`` rotated by ``g`` with ``grid_sample`` at any angle, 90-degree multiples included
        (no mask). Equals ``torch.rot90`` to rounding at multiples of 90 degrees."""
        g = self.group.coerce(g)
        self.validate(x)
        if not x.is_floating_point():
            raise InvalidArgument(
                f"{self.name}: interpolating {g.label} needs a floating-point image, got dtype "
                f"{x.dtype}; convert with x.float() or use a multiple of 90 degrees"
            )
        S = x.shape[-1]
        if S == 1:
            return x.clone()
        lead = x.shape[:-2]
        flat = x.reshape(-1, 1, S, S) if x.dim() == 2 else x.reshape(-1, x.shape[-3], S, S)
        grid = self._grid(g, S, x.dtype, x.device).expand(flat.shape[0], S, S, 2)
        y = F.grid_sample(flat, grid, mode=self.interpolation, padding_mode="zeros", align_corners=True)
        return y.reshape(*lead, S, S)

    def _grid(self, g: Element, S: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
        def make() -> torch.Tensor:
            # Normalised coordinates (align_corners=True): u along columns (right), v along rows
            # (down), both in [-1, 1] at the outermost pixel centres. Output pixel p samples the
            # source at R(-theta) p in the y-up frame, i.e. (u, v) -> (c u - s v, s u + c v).
            t = torch.linspace(-1.0, 1.0, S, dtype=torch.float64)
            v, u = torch.meshgrid(t, t, indexing="ij")
            c, s = math.cos(g.radians), math.sin(g.radians)
            return torch.stack((c * u - s * v, s * u + c * v), dim=-1)[None].to(dtype=dtype, device=device)

        return self._grids.get((g, S, dtype, str(device)), make)

    def mask(self, y: torch.Tensor) -> torch.Tensor:
        """``M y``: pixels outside the inscribed disc set to zero (``y`` itself when unmasked)."""
        if self.mask_kind is None:
            return y
        S = y.shape[-1]
        key = (S, str(y.device))
        m = self._masks.get(key)
        if m is None:
            m = self._masks[key] = disc_mask(S, y.device)
        return torch.where(m, y, torch.zeros((), dtype=y.dtype, device=y.device))
