"""The dihedral group D_N: the symmetries of the regular N-gon, N rotations and N reflections.

Element ``(k, f)`` (``0 <= k < N``, ``f in {0, 1}``) is "reflect ``f`` times, then rotate by
``theta_k = 2*pi*k/N``", with matrix

.. math::  M(k, f) = R(\\theta_k)\\, F^f, \\qquad F = \\mathrm{diag}(-1, 1),

``F`` the mirror ``x -> -x`` about the vertical axis (an image flipped left-right; escnn's
``flipRot2dOnR2(N)``, whose reflection axis is ``pi/2``). Since ``F R(t) = R(-t) F``:

.. math::  (k_1, f_1)(k_2, f_2) = (k_1 + (-1)^{f_1} k_2 \\bmod N,\\; f_1 \\oplus f_2), \\qquad
           (k, 1)^{-1} = (k, 1).

Elements are listed rotations first, then reflections (escnn's ``DihedralGroup.elements``
order). ``C_N`` embeds as ``f = 0``.

>>> G = D(4)
>>> [g.label for g in G.elements()][:2], G.element(index=1, flip=True).label
(['D4[0] (0°)', 'D4[1] (90°)'], 'D4[1] (flip, then 90°)')
>>> g = G.element(index=1, flip=True)
>>> (g * g).is_identity, g.parity
(True, -1)
"""

from __future__ import annotations

import functools
import math
from typing import Any

import torch

from eqcheck.errors import InvalidArgument, check_int, check_positive_int
from eqcheck.groups.base import (
    Element,
    Group,
    as_generator,
    balanced_parities,
    format_degrees,
    one_parametrisation,
    rotation_matrix_2d,
)

__all__ = ["DihedralGroup", "D", "REFLECTION_2D", "planar_matrix", "planar_key_from_matrix"]

#: ``F = diag(-1, 1)``: the mirror ``x -> -x`` (left-right on screen) of every planar reflection group.
REFLECTION_2D = torch.diag(torch.tensor([-1.0, 1.0], dtype=torch.float64))


def planar_matrix(theta: float, flip: int) -> torch.Tensor:
    """``R(theta) F^flip`` (float64 2x2)."""
    m = rotation_matrix_2d(theta)
    return m @ REFLECTION_2D if flip else m


def planar_key_from_matrix(group_name: str, matrix: Any, atol: float = 1e-6) -> tuple[float, int]:
    """``(theta, flip)`` with ``matrix == R(theta) F^flip`` (validated orthogonal within ``atol``)."""
    m = torch.as_tensor(matrix, dtype=torch.float64).detach().cpu()
    if m.shape != (2, 2):
        raise InvalidArgument(f"{group_name}.element(matrix=...) expects a 2x2 orthogonal matrix, got shape {tuple(m.shape)}")
    err = float((m.T @ m - torch.eye(2, dtype=torch.float64)).abs().max())
    if err > atol:
        raise InvalidArgument(f"{group_name}.element(matrix=...) expects an orthogonal matrix, got |M^T M - I|max={err:.3g}")
    flip = 1 if float(torch.linalg.det(m)) < 0 else 0
    r = m @ REFLECTION_2D if flip else m  # F = F^-1
    return math.atan2(float(r[1, 0]), float(r[0, 0])), flip


def planar_label(name: str, rotation: str, flip: int) -> str:
    return f"{name} (flip, then {rotation})" if flip else f"{name} ({rotation})"


class DihedralGroup(Group):
    """D_N (order 2N); build it with :func:`D`."""

    is_finite = True
    matrix_size = 2

    def __init__(self, N: int):
        self.N = N
        self.order = 2 * N
        self.name = f"D{N}"

    def __reduce__(self):
        return (D, (self.N,))

    def identity(self) -> Element:
        return Element(self, (0, 0))

    def _compose_keys(self, a: tuple[int, int], b: tuple[int, int]) -> tuple[int, int]:
        sign = -1 if a[1] else 1
        return ((a[0] + sign * b[0]) % self.N, a[1] ^ b[1])

    def _inverse_key(self, a: tuple[int, int]) -> tuple[int, int]:
        return a if a[1] else ((-a[0]) % self.N, 0)

    def elements(self) -> list[Element]:
        """Rotations ``(0, 0) .. (N-1, 0)`` then reflections ``(0, 1) .. (N-1, 1)`` (escnn's order)."""
        return [Element(self, (k, f)) for f in (0, 1) for k in range(self.N)]

    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` elements drawn uniformly (Haar), with replacement, half of them reflections
        (:func:`~eqcheck.groups.base.balanced_parities`): a sample always meets both cosets."""
        n = self._check_n(n)
        gen = as_generator(generator)
        idx = torch.randint(0, self.N, (n,), generator=gen)
        flips = balanced_parities(n, gen)
        return [Element(self, (int(i), 1 if f < 0 else 0)) for i, f in zip(idx, flips)]

    def element(self, *, index: Any = None, matrix: Any = None, degrees: Any = None, radians: Any = None,
                flip: bool = False, **unknown: Any) -> Element:
        """The rotation by ``index=`` (or ``degrees=`` / ``radians=``, a multiple of 360/N), after a
        reflection when ``flip=True``; or the element of a 2x2 orthogonal ``matrix=``."""
        kind, value = one_parametrisation(
            self.name, ("index", "matrix", "degrees", "radians"),
            dict(index=index, matrix=matrix, degrees=degrees, radians=radians, **unknown))
        if kind == "matrix":
            theta, f = planar_key_from_matrix(self.name, value)
            return Element(self, (self._index_of(theta), f))
        if kind == "index":
            k = check_int(value, "index") % self.N
        else:
            theta = math.radians(float(value)) if kind == "degrees" else float(value)
            k = self._index_of(theta)
        return Element(self, (k, 1 if flip else 0))

    def _index_of(self, theta: float) -> int:
        step = 2 * math.pi / self.N
        k = round(theta / step)
        if abs(theta - k * step) > 1e-9:
            raise InvalidArgument(
                f"{self.name}: {math.degrees(theta):.6g} degrees is not a multiple of 360/{self.N} degrees; "
                f"use O2() for arbitrary angles")
        return k % self.N

    def generators(self) -> list[Element]:
        """The rotation by 360/N degrees and a reflection generate D_N."""
        return ([Element(self, (1, 0))] if self.N > 1 else []) + [Element(self, (0, 1))]

    def special_elements(self) -> list[Element]:
        """The rotations by multiples of 90 degrees, with and without the reflection."""
        return [Element(self, (k, f)) for f in (0, 1) for k in range(self.N) if (4 * k) % self.N == 0]

    def _from_other(self, g: Element) -> Element | None:
        if isinstance(g.group, DihedralGroup) and self.N % g.group.N == 0:
            return Element(self, (g.key[0] * (self.N // g.group.N), g.key[1]))
        if g.group.name.startswith("C") and g.group.is_finite and hasattr(g.group, "N") and self.N % g.group.N == 0:
            return Element(self, (g.index * (self.N // g.group.N), 0))
        return None

    def embeds_into(self, other: Group) -> bool:
        if isinstance(other, DihedralGroup):
            return other.N % self.N == 0
        return other.name in ("O(2)", "O(3)")

    def _radians(self, g: Element) -> float | None:
        return None if g.key[1] else 2 * math.pi * g.key[0] / self.N

    def _index(self, g: Element) -> int:
        return g.key[0]

    def _parity(self, g: Element) -> int:
        return -1 if g.key[1] else 1

    def _matrix(self, g: Element) -> torch.Tensor:
        return planar_matrix(2 * math.pi * g.key[0] / self.N, g.key[1])

    def _label(self, g: Element) -> str:
        return planar_label(f"{self.name}[{g.key[0]}]", format_degrees(2 * math.pi * g.key[0] / self.N), g.key[1])

    def _is_identity(self, g: Element) -> bool:
        return g.key == (0, 0)


@functools.cache
def _dihedral(N: int) -> DihedralGroup:
    return DihedralGroup(N)


def D(N: int) -> DihedralGroup:
    """The dihedral group of order ``2N`` (``N >= 1``; cached: ``D(4) is D(4)``)."""
    return _dihedral(check_positive_int(N, "N"))
