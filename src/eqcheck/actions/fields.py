"""The action of a gspace's group on escnn feature fields: :class:`FieldTypeAction`.

For an escnn ``FieldType`` with fibre representation ``rho`` (read from the FieldType itself)
over a gspace whose group moves space by ``M_g``, a feature map ``x`` of shape ``(B, C, *grid)``
transforms as

.. math::  (g.x)(p) = \\rho(g)\\, x(M_g^{-1} p),

i.e. the channels are mixed by ``rho(g)`` and the grid is moved: rotated counter-clockwise on
screen (:class:`~eqcheck.actions.image.ImageRotation`; ``rot2dOnR2``), flipped left-right then
rotated (:class:`~eqcheck.actions.reflection.ImageReflection`; ``flipRot2dOnR2``, D_N and O(2)),
or rotated / inverted on a voxel grid (:class:`~eqcheck.actions.voxel.VoxelRotation`;
``rot3dOnR3``, ``flipRot3dOnR3``, ``octaOnR3``, ``fullOctaOnR3``, ``icoOnR3``, ...). This is escnn's
own ``GeometricTensor(x, field_type).transform(g).tensor`` (equal at exact elements: multiples of
90 degrees, the cube's symmetries; other elements are interpolated). Tensors without spatial
axes, ``(B, C)``, get the channel part only; escnn ``GeometricTensor`` inputs give
``GeometricTensor`` outputs.

The eqcheck group and the element map come from :mod:`eqcheck.interop.escnn` (the escnn element
that moves space as ``g`` does).

>>> from escnn import gspaces, nn  # doctest: +SKIP
>>> act = FieldTypeAction(nn.FieldType(gspaces.rot2dOnR2(8), 4 * [gspaces.rot2dOnR2(8).regular_repr]))  # doctest: +SKIP
>>> act.validate(torch.zeros(1, 31, 5, 5))  # doctest: +SKIP
Traceback (most recent call last):
eqcheck.errors.ShapeMismatch: FieldTypeAction(C8: 4 regular): expected 32 channels = 4 regular fields of C8 (dim 8), got 31 ...
"""

from __future__ import annotations

from typing import Any

import torch

from eqcheck.actions.base import Action
from eqcheck.actions.cache import LRU
from eqcheck.actions.image import ImageRotation
from eqcheck.actions.reflection import ImageReflection
from eqcheck.actions.voxel import VoxelRotation
from eqcheck.interop.escnn import eqcheck_group, escnn_element
from eqcheck.errors import InvalidArgument, ShapeMismatch
from eqcheck.groups import DihedralGroup, Element, Group, O2Group

__all__ = ["FieldTypeAction", "describe_field_type"]

_CACHE_SIZE = 1024


def _is_field_type(ft: Any) -> bool:
    return type(ft).__name__ == "FieldType" and type(ft).__module__.startswith("escnn")


def _is_geometric_tensor(x: Any) -> bool:
    return type(x).__name__ == "GeometricTensor" and type(x).__module__.startswith("escnn")


def describe_field_type(field_type: Any) -> str:
    """The fields in order, runs of equal ones merged: ``"4 regular fields of C8 (dim 8)"``,
    ``"2 regular (dim 8) + 1 irrep_1 (dim 2) fields of C8"``."""
    runs: list[list] = []
    for rep in field_type.representations:
        if runs and runs[-1][1] == rep.name:
            runs[-1][0] += 1
        else:
            runs.append([1, rep.name, rep.size])
    G = field_type.fibergroup.name
    if len(runs) == 1:
        n, name, size = runs[0]
        return f"{n} {name} field{'s' if n > 1 else ''} of {G} (dim {size})"
    return " + ".join(f"{n} {name} (dim {size})" for n, name, size in runs) + f" fields of {G}"


def _eqcheck_group(field_type: Any) -> Group:
    return eqcheck_group(field_type.gspace)


def _spatial_action(group: Group, dim: int, interpolation: str, mask: str | None) -> Action:
    if dim == 3:
        if mask is not None:
            raise InvalidArgument(f"mask={mask!r} is for 2D images; voxel grids take no mask")
        return VoxelRotation(group, interpolation="bilinear" if interpolation == "bicubic" else interpolation)
    if isinstance(group, (DihedralGroup, O2Group)):
        return ImageReflection(group, interpolation=interpolation, mask=mask)
    return ImageRotation(group, interpolation=interpolation, mask=mask)


class FieldTypeAction(Action):
    """The action of C_N / SO(2) on tensors of an escnn ``FieldType`` (channel axis 1).

    **Arguments:**

    - ``field_type``: an ``escnn.nn.FieldType`` of a 2D or 3D gspace (see the module docstring).
    - ``interpolation``, ``mask``: for the spatial part, as in :class:`ImageRotation` (``mask``:
      2D only).
    - ``spatial``: ``None`` (default) accepts ``(B, C)`` and ``(B, C, *grid)``; ``True`` only the
      latter; ``False`` only the former (then every element acts exactly).
    """

    def __init__(self, field_type: Any, interpolation: str = "bilinear", mask: str | None = None,
                 spatial: bool | None = None):
        if not _is_field_type(field_type):
            raise InvalidArgument(
                f"FieldTypeAction expects an escnn.nn.FieldType, got {field_type!r} of type {type(field_type).__name__}"
            )
        super().__init__(_eqcheck_group(field_type))
        if spatial not in (None, True, False):
            raise InvalidArgument(f"spatial must be None, True or False, got spatial={spatial!r}")
        self.field_type = field_type
        self.spatial = spatial
        self.grid_dim = int(field_type.gspace.dimensionality)
        self.image = _spatial_action(self.group, self.grid_dim, interpolation, mask)
        self.always_exact = spatial is False
        self.name = f"FieldTypeAction({self.group.name}: {describe_field_type(field_type).split(' field')[0]})"
        self._cache = LRU(_CACHE_SIZE)

    def escnn_element(self, g: Element) -> Any:
        """The escnn fibre-group element that moves space as ``g`` does (same angle for C_N / SO(2))."""
        return escnn_element(self.field_type.gspace, self.group.coerce(g))

    def fibre_matrix(self, g: Element) -> torch.Tensor:
        """``rho(g)`` read from the FieldType: float64 ``(C, C)``, cached per element."""
        g = self.group.coerce(g)
        return self._cache.get(g, lambda: torch.as_tensor(
            self.field_type.representation(self.escnn_element(g)), dtype=torch.float64).clone())

    def is_exact(self, g: Element) -> bool:
        """True when the spatial part is exact (multiples of 90 degrees, the cube's symmetries),
        always without spatial axes."""
        g = self.group.coerce(g)
        return True if self.spatial is False else self.image.is_exact(g)

    def validate(self, x: Any) -> None:
        if _is_geometric_tensor(x):
            if x.type != self.field_type:
                raise ShapeMismatch(
                    f"{self.name}: the GeometricTensor has field type {x.type} but this action is for "
                    f"{self.field_type}; build the action from the tensor's own type (x.type)"
                )
            x = x.tensor
        if not isinstance(x, torch.Tensor):
            raise InvalidArgument(
                f"{self.name}: expected a torch.Tensor (B, C, H, W) / (B, C) or an escnn GeometricTensor, "
                f"got {type(x).__name__}"
            )
        full = 2 + self.grid_dim
        allowed = {None: (2, full), True: (full,), False: (2,)}[self.spatial]
        if x.dim() not in allowed:
            layouts = " or ".join({2: "(B, C)", 4: "(B, C, H, W)", 5: "(B, C, D, H, W)"}[d] for d in allowed)
            raise ShapeMismatch(f"{self.name}: expected a tensor of shape {layouts}, got shape {tuple(x.shape)}")
        C_ = self.field_type.size
        if x.shape[1] != C_:
            raise ShapeMismatch(
                f"{self.name}: expected {C_} channels = {describe_field_type(self.field_type)}, got "
                f"{x.shape[1]} (shape {tuple(x.shape)}); channels are axis 1"
            )
        if x.dim() == full:
            self.image.validate(x)
        if not x.is_floating_point():
            raise InvalidArgument(f"{self.name}: expected a floating-point tensor, got dtype {x.dtype}")

    def apply(self, g: Element, x: Any) -> Any:
        if _is_geometric_tensor(x):
            from escnn.nn import GeometricTensor

            return GeometricTensor(self.apply(g, x.tensor), x.type)
        rho = self.fibre_matrix(g).to(dtype=x.dtype, device=x.device)
        y = torch.einsum("ij,bj...->bi...", rho, x)
        return self.image(g, y) if y.dim() == 2 + self.grid_dim else y

    def mask(self, y: Any) -> Any:
        if _is_geometric_tensor(y):
            from escnn.nn import GeometricTensor

            return GeometricTensor(self.mask(y.tensor), y.type)
        return self.image.mask(y) if y.dim() == 2 + self.grid_dim else y
