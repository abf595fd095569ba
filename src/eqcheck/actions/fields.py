"""The action of a planar rotation on escnn feature fields: :class:`FieldTypeAction`.

For an escnn ``FieldType`` of a 2D rotation gspace (``gspaces.rot2dOnR2(N)``: C_N;
``rot2dOnR2(-1)``: SO(2)) with fibre representation ``rho`` (read from the FieldType itself), a
feature map ``x`` of shape ``(B, C, H, W)`` transforms as

.. math::  (g.x)(p) = \\rho(g)\\, x(g^{-1} p),

i.e. the channels are mixed by ``rho(g)`` and the grid is rotated counter-clockwise on screen
(:class:`~eqcheck.actions.image.ImageRotation`). This is escnn's own
``GeometricTensor(x, field_type).transform(g).tensor`` (equal at multiples of 90 degrees; other
angles are interpolated). Tensors without spatial axes, ``(B, C)``, get the channel part only;
escnn ``GeometricTensor`` inputs give ``GeometricTensor`` outputs.

The eqcheck element of angle ``theta`` (C_N index ``k``: ``2*pi*k/N``) is mapped to the escnn
element of the same angle (``fibergroup.element(k)`` / ``fibergroup.element(theta)``).

>>> from escnn import gspaces, nn  # doctest: +SKIP
>>> act = FieldTypeAction(nn.FieldType(gspaces.rot2dOnR2(8), 4 * [gspaces.rot2dOnR2(8).regular_repr]))  # doctest: +SKIP
>>> act.validate(torch.zeros(1, 31, 5, 5))  # doctest: +SKIP
Traceback (most recent call last):
eqcheck.errors.ShapeMismatch: FieldTypeAction(C8: 4 regular): expected 32 channels = 4 regular fields of C8 (dim 8), got 31 ...
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import torch

from eqcheck.actions.base import Action
from eqcheck.actions.image import ImageRotation
from eqcheck.errors import InvalidArgument, ShapeMismatch
from eqcheck.groups import SO2, C, Element, Group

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
    G = field_type.fibergroup
    gspace = field_type.gspace
    if getattr(gspace, "dimensionality", None) != 2:
        raise InvalidArgument(
            f"FieldTypeAction handles 2D gspaces (rot2dOnR2), got a gspace of dimensionality "
            f"{getattr(gspace, 'dimensionality', '?')} ({gspace})"
        )
    kind = type(G).__name__
    if kind == "CyclicGroup":
        return C(int(G.order()))
    if kind == "SO2":
        return SO2()
    raise InvalidArgument(
        f"FieldTypeAction handles rotation gspaces (C_N: rot2dOnR2(N), SO(2): rot2dOnR2(-1)); got fibre "
        f"group {G.name} ({kind}). Reflection groups are not supported yet"
    )


class FieldTypeAction(Action):
    """The action of C_N / SO(2) on tensors of an escnn ``FieldType`` (channel axis 1).

    **Arguments:**

    - ``field_type``: an ``escnn.nn.FieldType`` of ``gspaces.rot2dOnR2(N)`` or ``rot2dOnR2(-1)``.
    - ``interpolation``, ``mask``: for the spatial part, as in :class:`ImageRotation`.
    - ``spatial``: ``None`` (default) accepts ``(B, C)`` and ``(B, C, H, W)``; ``True`` only the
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
        self.image = ImageRotation(self.group, interpolation=interpolation, mask=mask)
        self.always_exact = spatial is False
        self.name = f"FieldTypeAction({self.group.name}: {describe_field_type(field_type).split(' fields')[0]})"
        self._cache: OrderedDict = OrderedDict()

    def escnn_element(self, g: Element) -> Any:
        """The escnn fibre-group element of the same angle as ``g``."""
        g = self.group.coerce(g)
        G = self.field_type.fibergroup
        return G.element(g.index) if self.group.is_finite else G.element(g.radians)

    def fibre_matrix(self, g: Element) -> torch.Tensor:
        """``rho(g)`` read from the FieldType: float64 ``(C, C)``, cached per element."""
        g = self.group.coerce(g)
        m = self._cache.get(g)
        if m is None:
            rho = self.field_type.representation(self.escnn_element(g))
            m = torch.as_tensor(rho, dtype=torch.float64).clone()
            self._cache[g] = m
            if len(self._cache) > _CACHE_SIZE:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(g)
        return m

    def is_exact(self, g: Element) -> bool:
        """True when the spatial part is exact (multiples of 90 degrees), always without one."""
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
        allowed = {None: (2, 4), True: (4,), False: (2,)}[self.spatial]
        if x.dim() not in allowed:
            layouts = " or ".join({2: "(B, C)", 4: "(B, C, H, W)"}[d] for d in allowed)
            raise ShapeMismatch(f"{self.name}: expected a tensor of shape {layouts}, got shape {tuple(x.shape)}")
        C_ = self.field_type.size
        if x.shape[1] != C_:
            raise ShapeMismatch(
                f"{self.name}: expected {C_} channels = {describe_field_type(self.field_type)}, got "
                f"{x.shape[1]} (shape {tuple(x.shape)}); channels are axis 1"
            )
        if x.dim() == 4:
            self.image.validate(x)
        if not x.is_floating_point():
            raise InvalidArgument(f"{self.name}: expected a floating-point tensor, got dtype {x.dtype}")

    def apply(self, g: Element, x: Any) -> Any:
        if _is_geometric_tensor(x):
            from escnn.nn import GeometricTensor

            return GeometricTensor(self.apply(g, x.tensor), x.type)
        rho = self.fibre_matrix(g).to(dtype=x.dtype, device=x.device)
        y = torch.einsum("ij,bj...->bi...", rho, x)
        return self.image(g, y) if y.dim() == 4 else y

    def mask(self, y: Any) -> Any:
        if _is_geometric_tensor(y):
            from escnn.nn import GeometricTensor

            return GeometricTensor(self.mask(y.tensor), y.type)
        return self.image.mask(y) if y.dim() == 4 else y
