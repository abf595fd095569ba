"""SO(2), the rotations of the plane by any angle.

Element ``theta`` (stored in ``[0, 2*pi)``) has matrix
``R(theta) = [[cos theta, -sin theta], [sin theta, cos theta]]`` (counter-clockwise);
``compose(a, b) = a + b`` and ``inverse(a) = -a``, both mod ``2*pi``. The Haar measure is the
uniform angle. C_N elements embed by equal angle (:meth:`SO2Group.from_planar`).

>>> from eqcheck.groups import SO2, C
>>> SO2().element(degrees=30).label
'SO(2) (30°)'
>>> SO2().from_planar(C(8).element(index=2)).degrees
90.0
"""

from __future__ import annotations

import functools
import math
from typing import Any

import torch

from eqcheck.errors import check_finite_float
from eqcheck.groups.base import (
    Element,
    Group,
    angle_from_matrix_2d,
    as_generator,
    format_degrees,
    normalise_angle,
    off_quarter_turns,
    one_parametrisation,
    rotation_matrix_2d,
)

__all__ = ["SO2Group", "SO2"]

# Angles below this (in radians, either side of 0) count as the identity for ``is_identity``.
IDENTITY_ATOL = 1e-12


class SO2Group(Group):
    """SO(2); build it with :func:`SO2`."""

    name = "SO(2)"
    is_finite = False
    order = None
    matrix_size = 2

    def __reduce__(self):
        return (SO2, ())

    def identity(self) -> Element:
        return Element(self, 0.0)

    def _compose_keys(self, a: float, b: float) -> float:
        return normalise_angle(a + b)

    def _inverse_key(self, a: float) -> float:
        return normalise_angle(-a)

    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` angles drawn uniformly from ``[0, 2*pi)`` (the Haar measure)."""
        n = self._check_n(n)
        u = torch.rand(n, generator=as_generator(generator), dtype=torch.float64)
        return [Element(self, normalise_angle(2 * math.pi * float(t))) for t in u]

    def element(self, *, radians: Any = None, degrees: Any = None, matrix: Any = None, **unknown: Any) -> Element:
        """The rotation by ``radians=`` or ``degrees=``, or given by a 2x2 rotation ``matrix=``."""
        kind, value = one_parametrisation(
            self.name, ("radians", "degrees", "matrix"),
            dict(radians=radians, degrees=degrees, matrix=matrix, **unknown),
        )
        if kind == "radians":
            theta = check_finite_float(value, "radians")
        elif kind == "degrees":
            theta = math.radians(check_finite_float(value, "degrees"))
        else:
            theta = angle_from_matrix_2d(self.name, value)
        return Element(self, normalise_angle(theta))

    def from_planar(self, g: Element) -> Element:
        """The canonical embedding ``C_N -> SO(2)``: the SO(2) element of the same angle."""
        return self.coerce(g)

    def coverage_kinds(self) -> list[tuple[str, Any]]:
        """A rotation off the quarter turns: the quarter turns generate only C4."""
        return [("a rotation off the quarter turns", lambda g: off_quarter_turns(g.key))]

    def special_elements(self) -> list[Element]:
        """The identity and the rotations by 90, 180 and 270 degrees."""
        return [self.identity()] + [Element(self, k * math.pi / 2) for k in (1, 2, 3)]

    def _from_other(self, g: Element) -> Element | None:
        r = g.radians
        return None if r is None else Element(self, normalise_angle(r))

    def embeds_into(self, other: Group) -> bool:
        return other.name in ("SO(2)", "SO(3)", "O(2)", "O(3)")

    def _radians(self, g: Element) -> float:
        return g.key

    def _matrix(self, g: Element) -> torch.Tensor:
        return rotation_matrix_2d(g.key)

    def _label(self, g: Element) -> str:
        r = g.key if g.key <= math.pi else g.key - 2 * math.pi
        if abs(r) < 1e-3 and r != 0.0:  # near-identity: show the tiny angle with sign
            return f"SO(2) ({math.degrees(r):.3g}°)"
        return f"SO(2) ({format_degrees(g.key)})"

    def _is_identity(self, g: Element) -> bool:
        return min(g.key, 2 * math.pi - g.key) <= IDENTITY_ATOL


@functools.cache
def SO2() -> SO2Group:
    """The group SO(2) (cached: ``SO2() is SO2()``)."""
    return SO2Group()
