"""Rotations of voxel grids: :class:`VoxelRotation` (SO(3), O(3) and the cube's symmetry groups).

A voxel tensor is ``(..., C, D, H, W)`` with ``D == H == W``; voxel ``(d, h, w)`` sits at the
point ``p`` with array coordinates ``a = A p`` about the grid centre, where

.. math::  (d, h, w) = (-z, -y, x), \\qquad A = \\begin{pmatrix}0&0&-1\\\\0&-1&0\\\\1&0&0\\end{pmatrix}

(``w`` to the right and ``h`` down, as the columns and rows of an image; escnn's 3D gspaces'
convention, measured against ``GeometricTensor.transform`` for all 24 elements of ``octaOnR3``).
An element with orthogonal matrix ``M`` acts by ``(g.x)(a) = x(A M^{-1} A^{-1} a)``.

The 24 rotations of the cube (and with O(3) the 48 signed permutations, inversion included) map
the cubic grid onto itself: they are exact index permutations (``is_exact`` True). Every other
rotation resamples trilinearly (``grid_sample``, zeros outside) and is approximate, as rotations
by 45 degrees are in 2D.

>>> import torch
>>> from eqcheck.groups import Octahedral, SO3
>>> act = VoxelRotation(SO3())
>>> act.is_exact(SO3().element(degrees=90, axis=(1, 0, 0))), act.is_exact(SO3().element(degrees=45))
(True, False)
>>> x = torch.rand(1, 2, 5, 5, 5)
>>> g = SO3().element(degrees=90)
>>> torch.equal(act(g, x), torch.rot90(x, 1, dims=(-2, -1)))  # about z: the image rotation of each slice
True
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F

from eqcheck.actions.base import Action
from eqcheck.actions.cache import LRU
from eqcheck.errors import InvalidArgument, ShapeMismatch, check_ndim_at_least, check_one_of
from eqcheck.groups import O3, Element, Group

__all__ = ["VoxelRotation", "ARRAY_FROM_SPACE", "signed_permutation"]

#: ``A``: array coordinates (d, h, w) of a point (x, y, z): ``(-z, -y, x)``.
ARRAY_FROM_SPACE = torch.tensor([[0.0, 0.0, -1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]], dtype=torch.float64)
EXACT_ATOL = 1e-9
_CACHE_SIZE = 64


def signed_permutation(m: torch.Tensor) -> bool:
    """True when ``m`` is a signed permutation matrix (entries 0 and +-1, within 1e-9)."""
    r = m.round()
    return bool((m - r).abs().max() <= EXACT_ATOL) and bool((r.abs().sum(0) == 1).all()) and bool((r.abs().sum(1) == 1).all())


class VoxelRotation(Action):
    """Rotate (and, for O(3) / FullOctahedral, invert) cubic voxel grids ``(..., C, S, S, S)``.

    **Arguments:**

    - ``group``: ``SO3()``, ``O3()``, ``Octahedral()``, ``Octahedral(reflections=True)``, or any
      group that embeds into O(3).
    - ``interpolation``: ``"bilinear"`` (trilinear, default) or ``"nearest"``, for elements that
      are not symmetries of the cube.
    """

    always_exact = False

    def __init__(self, group: Group, interpolation: str = "bilinear"):
        super().__init__(group)
        if group.matrix_size != 3 or not group.embeds_into(O3()):
            raise InvalidArgument(f"VoxelRotation needs a group of 3D rotations (embedding into O(3)), got {group.name}")
        self.interpolation = check_one_of(interpolation, ("bilinear", "nearest"), "interpolation")
        self.always_exact = group.is_finite and all(signed_permutation(g.matrix) for g in group.elements())
        self.name = f"VoxelRotation({group.name}, {interpolation})"
        self._cache = LRU(_CACHE_SIZE)

    def array_matrix(self, g: Element) -> torch.Tensor:
        """``A M^{-1} A^{-1}``: the map from output to source array coordinates (float64)."""
        M = O3().coerce(self.group.coerce(g)).matrix
        return ARRAY_FROM_SPACE @ M.T @ ARRAY_FROM_SPACE.T

    def is_exact(self, g: Element) -> bool:
        """True for the symmetries of the cube (signed permutation matrices)."""
        return signed_permutation(O3().coerce(self.group.coerce(g)).matrix)

    def validate(self, x: Any) -> None:
        if not isinstance(x, torch.Tensor):
            raise InvalidArgument(f"{self.name}: expected a voxel tensor (..., C, D, H, W), got {type(x).__name__}")
        check_ndim_at_least(x.shape, 3, self.name, "(..., C, D, H, W)")
        if not x.shape[-1] == x.shape[-2] == x.shape[-3]:
            raise ShapeMismatch(
                f"{self.name}: expected a cubic grid (D == H == W) to rotate about its centre, got "
                f"{tuple(x.shape[-3:])}; crop or pad to a cube first")

    def _key(self, g: Element, S: int, dtype: torch.dtype, device: Any, exact: bool) -> tuple:
        return (g, S, dtype if not exact else None, str(device))

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        S = x.shape[-1]
        B = self.array_matrix(g)
        if self.is_exact(g):

            def make_index() -> torch.Tensor:
                c = (S - 1) / 2
                grid = torch.stack(torch.meshgrid(*[torch.arange(S, dtype=torch.float64)] * 3, indexing="ij"), -1) - c
                return (grid @ B.T + c).round().long().to(x.device)

            src = self._cache.get(self._key(g, S, x.dtype, x.device, True), make_index)
            return x[..., src[..., 0], src[..., 1], src[..., 2]]
        return self._interpolate(g, B, x)

    def _interpolate(self, g: Element, B: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        if not x.is_floating_point():
            raise InvalidArgument(f"{self.name}: interpolating {g.label} needs a floating-point grid, got {x.dtype}")
        S = x.shape[-1]
        if S == 1:
            return x.clone()

        def make_grid() -> torch.Tensor:
            t = torch.linspace(-1.0, 1.0, S, dtype=torch.float64)
            a = torch.stack(torch.meshgrid(t, t, t, indexing="ij"), -1)  # (d, h, w) normalised
            return (a @ B.T).flip(-1)[None].to(dtype=x.dtype, device=x.device)  # grid_sample wants (w, h, d)

        grid = self._cache.get(self._key(g, S, x.dtype, x.device, False), make_grid)
        lead = x.shape[:-4] if x.dim() >= 4 else ()
        flat = x.reshape(-1, x.shape[-4] if x.dim() >= 4 else 1, S, S, S)
        y = F.grid_sample(flat, grid.expand(flat.shape[0], S, S, S, 3), mode=self.interpolation,
                          padding_mode="zeros", align_corners=True)
        return y.reshape(*lead, *x.shape[-4:]) if x.dim() >= 4 else y.reshape(x.shape)
