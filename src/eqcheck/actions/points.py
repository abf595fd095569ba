"""Rotation of 3D point sets and meshes: :class:`PointsRotation`.

Points are rows, ``x`` of shape ``(..., n, 3)``; an element with 3x3 matrix ``R`` acts by

.. math::  g.x = x R^\\top   \\quad (\\text{each row } p \\mapsto R p).

SO(3) elements act by their own matrix. C_N and SO(2) elements act through the canonical
embedding ``theta -> Rz(theta)`` (math frame: x right, y up, z toward the viewer). With
``frame="camera"`` (x right, y down, z forward; docs/CONVENTIONS.md) the same element acts by
``P R P`` with ``P = diag(1, -1, -1)``, i.e. ``Rz(-theta)`` for planar elements: the law that an
image turned counter-clockwise on screen by ``theta`` has its camera-frame mesh turned by
``Rz(-theta)``. Every element acts exactly (a matrix product).

>>> import torch
>>> from eqcheck.groups import C
>>> p = torch.tensor([[1.0, 0.0, 5.0]])
>>> PointsRotation(C(4))(C(4).element(index=1), p).round().tolist()
[[0.0, 1.0, 5.0]]
>>> PointsRotation(C(4), frame="camera")(C(4).element(index=1), p).round().tolist()
[[0.0, -1.0, 5.0]]
"""

from __future__ import annotations

from typing import Any

import torch

from eqcheck.actions.base import Action
from eqcheck.errors import InvalidArgument, ShapeMismatch, check_one_of
from eqcheck.groups import SO3, Element, Group

__all__ = ["PointsRotation", "CAMERA_FROM_MATH"]

# P = diag(1, -1, -1): math frame <-> camera frame (P = P^T = P^-1).
CAMERA_FROM_MATH = torch.diag(torch.tensor([1.0, -1.0, -1.0], dtype=torch.float64))


class PointsRotation(Action):
    """Rotate points ``(..., n, 3)`` by SO(3), or by C_N / SO(2) through ``theta -> Rz(theta)``.

    **Arguments:**

    - ``group``: ``SO3()``, ``SO2()`` or ``C(N)``.
    - ``frame``: ``"math"`` (default; ``R`` as given) or ``"camera"`` (``P R P``: ``Rz(-theta)``).
    """

    always_exact = True

    def __init__(self, group: Group, frame: str = "math"):
        super().__init__(group)
        if not group.embeds_into(SO3()):
            raise InvalidArgument(f"PointsRotation needs a group that embeds into SO(3), got {group.name}")
        self.frame = check_one_of(frame, ("math", "camera"), "frame")
        self.name = f"PointsRotation({group.name}" + (", camera frame)" if frame == "camera" else ")")

    def rotation(self, g: Element) -> torch.Tensor:
        """The 3x3 float64 matrix applied to every point (``P R P`` in the camera frame)."""
        R = SO3().coerce(self.group.coerce(g)).matrix
        return CAMERA_FROM_MATH @ R @ CAMERA_FROM_MATH if self.frame == "camera" else R

    def validate(self, x: Any) -> None:
        if not isinstance(x, torch.Tensor):
            raise InvalidArgument(f"{self.name}: expected a tensor of points (..., n, 3), got {type(x).__name__}")
        if x.dim() < 1 or x.shape[-1] != 3:
            raise ShapeMismatch(
                f"{self.name}: expected points as rows, shape (..., n, 3), got shape {tuple(x.shape)}; "
                f"transpose (..., 3, n) data with x.transpose(-1, -2)"
            )
        if not x.is_floating_point():
            raise InvalidArgument(f"{self.name}: expected floating-point points, got dtype {x.dtype}")

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        R = self.rotation(g).to(dtype=x.dtype, device=x.device)
        return x @ R.T
