"""Rigid motions of 3D (or 2D) points: positions move, vectors do not translate.

For an element ``(r, t)`` of ``E(n)`` / ``SE(n)`` with orthogonal part ``R`` (a rotation, or for
E(n) possibly a reflection or the inversion) and translation ``t``:

.. math::  \\text{positions: } g.x = x R^\\top + t, \\qquad
           \\text{vectors: } g.v = v R^\\top, \\qquad
           \\text{pseudo-vectors: } g.w = \\det(R)\\, w R^\\top,

row-wise on ``(..., n, dim)``. Positions are absolute points (atoms, vertices); vectors are
differences of positions and derivatives along them (relative vectors, velocities, forces:
``F = -dE/dx`` is unchanged by a translation); pseudo-vectors are cross products of vectors
(torques, angular momenta, normals of oriented triangles), which the inversion leaves alone.
Elements of the rotation groups act with ``t = 0``. Every element acts exactly.

>>> import torch
>>> from eqcheck.groups import E
>>> G = E(3)
>>> g = G.element(translation=(1.0, 2.0, 3.0))
>>> Positions(G)(g, torch.zeros(1, 3)).tolist(), Vectors(G)(g, torch.ones(1, 3)).tolist()
([[1.0, 2.0, 3.0]], [[1.0, 1.0, 1.0]])
"""

from __future__ import annotations

from typing import Any

import torch

from eqcheck.actions.base import Action
from eqcheck.errors import InvalidArgument, ShapeMismatch
from eqcheck.groups import E, Element, EuclideanGroup, Group

__all__ = ["Positions", "Vectors", "PseudoVectors"]


class _Motion(Action):
    always_exact = True
    kind = ""

    def __init__(self, group: Group):
        super().__init__(group)
        if isinstance(group, EuclideanGroup):
            self.euclid = group
        elif group.matrix_size in (2, 3) and group.embeds_into(E(group.matrix_size).rotations):
            self.euclid = E(group.matrix_size)
        else:
            raise InvalidArgument(
                f"{type(self).__name__} needs E(n) / SE(n) (eqcheck.groups.E) or a rotation group of the plane or "
                f"space, got {group.name}")
        self.dim = self.euclid.n
        self.name = f"{type(self).__name__}({group.name})"

    def parts(self, g: Element) -> tuple[torch.Tensor, torch.Tensor]:
        """``(R, t)``: the orthogonal part and the translation of ``g`` (float64)."""
        h = self.euclid.coerce(self.group.coerce(g))
        return self.euclid.rotation_part(h).matrix, h.translation

    def validate(self, x: Any) -> None:
        if not isinstance(x, torch.Tensor):
            raise InvalidArgument(f"{self.name}: expected a tensor of {self.kind} (..., n, {self.dim}), got {type(x).__name__}")
        if x.dim() < 1 or x.shape[-1] != self.dim:
            raise ShapeMismatch(
                f"{self.name}: expected {self.kind} as rows, shape (..., n, {self.dim}), got shape {tuple(x.shape)}; "
                f"transpose ({self.dim}, n) data with x.transpose(-1, -2)")
        if not x.is_floating_point():
            raise InvalidArgument(f"{self.name}: expected floating-point {self.kind}, got dtype {x.dtype}")


class Positions(_Motion):
    """Absolute positions ``(..., n, dim)``: rotated and translated, ``x R^T + t``."""

    kind = "positions"

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        R, t = self.parts(g)
        return x @ R.to(x).T + t.to(x)


class Vectors(_Motion):
    """Vectors ``(..., n, dim)`` (relative positions, forces, velocities): ``v R^T``, no translation."""

    kind = "vectors"

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        R, _ = self.parts(g)
        return x @ R.to(x).T


class PseudoVectors(_Motion):
    """Pseudo-vectors ``(..., n, 3)`` (cross products): ``det(R) w R^T``, no translation."""

    kind = "pseudo-vectors"

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        R, _ = self.parts(g)
        return torch.linalg.det(R).item() * (x @ R.to(x).T)
