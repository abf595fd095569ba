"""Rotations and reflections of images, on the pixel grid: :class:`ImageReflection` (D_N, O(2)).

The element ``(theta, f)`` of matrix ``R(theta) F^f`` (``F = diag(-1, 1)``, the mirror
``x -> -x``; :mod:`eqcheck.groups.dihedral`) acts on images ``(..., C, H, W)`` by

.. math::  g.x = \\mathrm{rot}_\\theta(\\mathrm{flip}^f(x)), \\qquad \\mathrm{flip}(x) = x[..., ::-1]
           \\text{ (columns reversed: left-right)},

with ``rot_theta`` the counter-clockwise rotation of :class:`~eqcheck.actions.image.ImageRotation`.
This is escnn's ``GeometricTensor.transform`` for ``gspaces.flipRot2dOnR2(N)`` (element
``(f, k)``; measured equal for every element of D4). The flip is an exact index permutation on
any grid, so exactly the elements whose rotation is a multiple of 90 degrees are exact.

>>> import torch
>>> from eqcheck.groups import D
>>> act = ImageReflection(D(4))
>>> x = torch.arange(4.0).reshape(1, 1, 2, 2)
>>> act(D(4).element(index=0, flip=True), x).tolist()
[[[[1.0, 0.0], [3.0, 2.0]]]]
>>> ImageReflection(D(8)).is_exact(D(8).element(index=1, flip=True))
False
"""

from __future__ import annotations

from typing import Any

import torch

from eqcheck.actions.base import Action
from eqcheck.actions.image import ImageRotation
from eqcheck.errors import InvalidArgument
from eqcheck.groups import SO2, C, DihedralGroup, Element, Group, O2Group

__all__ = ["ImageReflection", "rotation_and_flip"]


def rotation_and_flip(g: Element) -> tuple[Element, int]:
    """``(r, f)``: the rotation part of ``g = r F^f`` as a C_N / SO(2) element, and the flip bit."""
    if isinstance(g.group, DihedralGroup):
        return C(g.group.N).element(index=g.key[0]), g.key[1]
    if isinstance(g.group, O2Group):
        return SO2().element(radians=g.key[0]), g.key[1]
    raise InvalidArgument(f"expected an element of D(N) or O(2), got {g.label}")


class ImageReflection(Action):
    """D_N or O(2) acting on square images ``(..., C, H, W)``: flip left-right, then rotate.

    **Arguments:**

    - ``group``: ``D(N)`` or ``O2()``.
    - ``interpolation``, ``mask``: for the rotation part, as in :class:`ImageRotation`.
    """

    always_exact = False

    def __init__(self, group: Group, interpolation: str = "bilinear", mask: str | None = None):
        super().__init__(group)
        if not isinstance(group, (DihedralGroup, O2Group)):
            raise InvalidArgument(
                f"ImageReflection acts by D(N) or O2() (rotations and reflections); got {group.name}. "
                f"For rotations only use ImageRotation")
        rot_group = C(group.N) if isinstance(group, DihedralGroup) else SO2()
        self.rotation = ImageRotation(rot_group, interpolation=interpolation, mask=mask)
        self.name = f"ImageReflection({group.name}, {interpolation}" + (", circle mask)" if mask else ")")

    def is_exact(self, g: Element) -> bool:
        """True when the rotation part is a multiple of 90 degrees (the flip is always exact)."""
        r, _ = rotation_and_flip(self.group.coerce(g))
        return self.rotation.is_exact(r)

    def validate(self, x: Any) -> None:
        self.rotation.validate(x)

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        r, f = rotation_and_flip(g)
        y = torch.flip(x, dims=(-1,)) if f else x
        return self.rotation.apply(r, y)

    def mask(self, y: Any) -> Any:
        return self.rotation.mask(y)
