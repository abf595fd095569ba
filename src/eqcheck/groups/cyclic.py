"""The cyclic group C_N: rotations of the plane by multiples of ``2*pi/N``.

Element ``k`` (``0 <= k < N``) has angle ``theta_k = 2*pi*k/N`` and matrix ``R(theta_k)``;
``compose(k, l) = (k + l) mod N``, ``inverse(k) = -k mod N``. The index order is escnn's
(``escnn.group.cyclic_group(N).elements``), so regular representations agree channel for channel.

>>> from eqcheck.groups import C
>>> G = C(4)
>>> [g.label for g in G.elements()]
['C4[0] (0°)', 'C4[1] (90°)', 'C4[2] (180°)', 'C4[3] (270°)']
>>> G.element(degrees=270) == G.element(index=-1)
True
"""

from __future__ import annotations

import functools
import math
from typing import Any

import torch

from eqcheck.errors import InvalidArgument, check_finite_float, check_int, check_positive_int
from eqcheck.groups.base import (
    Element,
    Group,
    angle_from_matrix_2d,
    as_generator,
    format_degrees,
    one_parametrisation,
    rotation_matrix_2d,
)

__all__ = ["CyclicGroup", "C"]

# An angle counts as a multiple of 2*pi/N when it is within this many radians of one.
ANGLE_ATOL = 1e-9


class CyclicGroup(Group):
    """C_N, the rotations by ``2*pi*k/N``; build it with :func:`C`."""

    is_finite = True
    matrix_size = 2

    def __init__(self, N: int):
        self.N = N
        self.order = N
        self.name = f"C{N}"

    def __reduce__(self):
        return (C, (self.N,))

    def identity(self) -> Element:
        return Element(self, 0)

    def _compose_keys(self, a: int, b: int) -> int:
        return (a + b) % self.N

    def _inverse_key(self, a: int) -> int:
        return (-a) % self.N

    def elements(self) -> list[Element]:
        """The N elements in index order ``0, 1, ..., N-1`` (identity first, escnn's order)."""
        return [Element(self, k) for k in range(self.N)]

    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` indices drawn uniformly (the Haar measure of a finite group), with replacement."""
        n = self._check_n(n)
        idx = torch.randint(0, self.N, (n,), generator=as_generator(generator))
        return [Element(self, int(k)) for k in idx]

    def element(
        self, *, index: Any = None, radians: Any = None, degrees: Any = None, matrix: Any = None, **unknown: Any
    ) -> Element:
        """The element with the given ``index`` (taken mod N), angle (``radians=`` / ``degrees=``,
        which must be a multiple of 360/N degrees) or 2x2 rotation ``matrix``."""
        kind, value = one_parametrisation(
            self.name, ("index", "radians", "degrees", "matrix"),
            dict(index=index, radians=radians, degrees=degrees, matrix=matrix, **unknown),
        )
        if kind == "index":
            return Element(self, check_int(value, "index") % self.N)
        if kind == "radians":
            theta = check_finite_float(value, "radians")
        elif kind == "degrees":
            theta = math.radians(check_finite_float(value, "degrees"))
        else:
            theta = angle_from_matrix_2d(self.name, value)
        return Element(self, self._index_of_angle(theta, f"{kind}={value!r}"))

    def _index_of_angle(self, theta: float, what: str) -> int:
        step = 2 * math.pi / self.N
        k = round(theta / step)
        if abs(theta - k * step) > ANGLE_ATOL:
            raise InvalidArgument(
                f"{self.name}.element({what}) is not a multiple of 360/{self.N} = "
                f"{360 / self.N:g} degrees (off by {math.degrees(theta - k * step):.3g} degrees); "
                f"use SO2() for arbitrary angles"
            )
        return k % self.N

    def generators(self) -> list[Element]:
        """``C_N[1]`` (the rotation by 360/N degrees) generates C_N."""
        return [Element(self, 1)] if self.N > 1 else []

    def special_elements(self) -> list[Element]:
        """The identity and every element whose angle is a multiple of 90 degrees."""
        return [g for g in self.elements() if (4 * g.key) % self.N == 0]

    def _from_other(self, g: Element) -> Element | None:
        if isinstance(g.group, CyclicGroup) and self.N % g.group.N == 0:
            return Element(self, g.key * (self.N // g.group.N))
        r = g.radians
        if r is None:
            return None
        step = 2 * math.pi / self.N
        k = round(r / step)
        if abs(r - k * step) > ANGLE_ATOL:
            return None
        return Element(self, k % self.N)

    def embeds_into(self, other: Group) -> bool:
        if isinstance(other, CyclicGroup) or type(other).__name__ == "DihedralGroup":
            return other.N % self.N == 0
        return other.name in ("SO(2)", "SO(3)", "O(2)", "O(3)")

    def _radians(self, g: Element) -> float:
        return 2 * math.pi * g.key / self.N

    def _index(self, g: Element) -> int:
        return g.key

    def _matrix(self, g: Element) -> torch.Tensor:
        return rotation_matrix_2d(self._radians(g))

    def _label(self, g: Element) -> str:
        return f"{self.name}[{g.key}] ({format_degrees(self._radians(g))})"

    def _is_identity(self, g: Element) -> bool:
        return g.key == 0


@functools.cache
def _cyclic(N: int) -> CyclicGroup:
    return CyclicGroup(N)


def C(N: int) -> CyclicGroup:
    """The cyclic group of order ``N >= 1`` (cached: ``C(8) is C(8)``)."""
    return _cyclic(check_positive_int(N, "N"))
