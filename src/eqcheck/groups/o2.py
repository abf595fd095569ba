"""O(2): all rotations and reflections of the plane.

Element ``(theta, f)`` (``theta in [0, 2*pi)``, ``f in {0, 1}``) has matrix ``R(theta) F^f`` with
``F = diag(-1, 1)`` (the left-right mirror, as for :mod:`eqcheck.groups.dihedral`), and

.. math::  (\\theta_1, f_1)(\\theta_2, f_2) = (\\theta_1 + (-1)^{f_1}\\theta_2,\\; f_1 \\oplus f_2).

The Haar measure is the uniform angle times a fair coin for ``f``. SO(2), C_N and D_N embed.

>>> g = O2().element(degrees=30, flip=True)
>>> g.label, g.parity, (g * g).is_identity
('O(2) (flip, then 30°)', -1, True)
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
    as_generator,
    balanced_parities,
    format_degrees,
    normalise_angle,
    off_quarter_turns,
    one_parametrisation,
)
from eqcheck.groups.dihedral import DihedralGroup, planar_key_from_matrix, planar_label, planar_matrix

__all__ = ["O2Group", "O2"]

IDENTITY_ATOL = 1e-12


class O2Group(Group):
    """O(2); build it with :func:`O2`."""

    name = "O(2)"
    is_finite = False
    order = None
    matrix_size = 2

    def __reduce__(self):
        return (O2, ())

    def identity(self) -> Element:
        return Element(self, (0.0, 0))

    def _compose_keys(self, a: tuple[float, int], b: tuple[float, int]) -> tuple[float, int]:
        sign = -1.0 if a[1] else 1.0
        return (normalise_angle(a[0] + sign * b[0]), a[1] ^ b[1])

    def _inverse_key(self, a: tuple[float, int]) -> tuple[float, int]:
        return a if a[1] else (normalise_angle(-a[0]), 0)

    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` Haar elements: uniform angles, half of them after the reflection
        (:func:`~eqcheck.groups.base.balanced_parities`): a sample always meets both cosets."""
        n = self._check_n(n)
        gen = as_generator(generator)
        u = torch.rand(n, generator=gen, dtype=torch.float64)
        f = balanced_parities(n, gen)
        return [Element(self, (normalise_angle(2 * math.pi * float(t)), 1 if b < 0 else 0)) for t, b in zip(u, f)]

    def coverage_kinds(self) -> list[tuple[str, Any]]:
        """A rotation off the quarter turns (they generate only C4) and a reflection."""
        return [("a rotation off the quarter turns", lambda g: g.parity > 0 and off_quarter_turns(g.key[0])),
                ("a reflection", lambda g: g.parity < 0)]

    def element(self, *, radians: Any = None, degrees: Any = None, matrix: Any = None, flip: bool = False,
                **unknown: Any) -> Element:
        """The rotation by ``radians=`` / ``degrees=`` (after the reflection when ``flip=True``), or
        the element of a 2x2 orthogonal ``matrix=``."""
        kind, value = one_parametrisation(self.name, ("radians", "degrees", "matrix"),
                                          dict(radians=radians, degrees=degrees, matrix=matrix, **unknown))
        if kind == "matrix":
            theta, f = planar_key_from_matrix(self.name, value)
            return Element(self, (normalise_angle(theta), f))
        theta = check_finite_float(value, kind)
        theta = math.radians(theta) if kind == "degrees" else theta
        return Element(self, (normalise_angle(theta), 1 if flip else 0))

    def special_elements(self) -> list[Element]:
        """The rotations by multiples of 90 degrees, with and without the reflection."""
        return [Element(self, (k * math.pi / 2, f)) for f in (0, 1) for k in range(4)]

    def _from_other(self, g: Element) -> Element | None:
        if isinstance(g.group, DihedralGroup):
            return Element(self, (normalise_angle(2 * math.pi * g.key[0] / g.group.N), g.key[1]))
        r = g.radians
        if r is None or g.group.matrix_size != 2:
            return None
        return Element(self, (normalise_angle(r), 0))

    def embeds_into(self, other: Group) -> bool:
        return other.name in ("O(2)", "O(3)")

    def _radians(self, g: Element) -> float | None:
        return None if g.key[1] else g.key[0]

    def _parity(self, g: Element) -> int:
        return -1 if g.key[1] else 1

    def _matrix(self, g: Element) -> torch.Tensor:
        return planar_matrix(g.key[0], g.key[1])

    def _label(self, g: Element) -> str:
        return planar_label(self.name, format_degrees(g.key[0]), g.key[1])

    def _is_identity(self, g: Element) -> bool:
        return g.key[1] == 0 and min(g.key[0], 2 * math.pi - g.key[0]) <= IDENTITY_ATOL


@functools.cache
def O2() -> O2Group:
    """The group O(2) (cached)."""
    return O2Group()
