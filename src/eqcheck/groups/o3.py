"""O(3) = SO(3) x {1, inversion}: rotations and rotoreflections of space, with parity.

Element ``(q, s)``: a unit quaternion ``q`` (the rotation ``R(q)``, canonical as in
:mod:`eqcheck.groups.so3`) and a parity ``s in {+1, -1}``, with matrix ``s R(q)``. The inversion
``-I`` is central, so the group law is componentwise:

.. math::  (q_a, s_a)(q_b, s_b) = (q_a q_b,\\; s_a s_b), \\qquad (q, s)^{-1} = (\\bar q, s).

The Haar measure is SO(3)'s times a fair coin for ``s``. SO(3) embeds as ``s = +1``; C_N and
SO(2) through ``Rz``; D_N and O(2) by their 3x3 matrices ``[[M, 0], [0, 1]]`` (a planar mirror is
the inversion times a half-turn). A pseudo-vector (a cross product, an angular momentum)
transforms by ``R(q)``, a vector by ``s R(q)``: e3nn's irreps ``1e`` and ``1o``.

>>> G = O3()
>>> G.inversion().label, G.inversion().parity
('O(3) (inversion)', -1)
>>> G.element(degrees=90, parity=-1).matrix.round().tolist()
[[-0.0, 1.0, -0.0], [-1.0, -0.0, -0.0], [-0.0, -0.0, -1.0]]
"""

from __future__ import annotations

import functools
from typing import Any

import torch

from eqcheck.errors import InvalidArgument
from eqcheck.groups.base import Element, Group, as_generator, balanced_parities, on_cube
from eqcheck.groups.dihedral import DihedralGroup
from eqcheck.groups.o2 import O2Group
from eqcheck.groups.so3 import SO3, Quaternion, SO3Group, matrix_to_quaternion

__all__ = ["O3Group", "O3"]


class O3Group(Group):
    """O(3); build it with :func:`O3`."""

    name = "O(3)"
    is_finite = False
    order = None
    matrix_size = 3

    def __reduce__(self):
        return (O3, ())

    @property
    def rotations(self) -> SO3Group:
        return SO3()

    def identity(self) -> Element:
        return Element(self, (SO3().identity().key, 1))

    def inversion(self) -> Element:
        """``-I``: every point through the origin."""
        return Element(self, (SO3().identity().key, -1))

    def _compose_keys(self, a: tuple[Quaternion, int], b: tuple[Quaternion, int]) -> tuple[Quaternion, int]:
        return (SO3().compose(Element(SO3(), a[0]), Element(SO3(), b[0])).key, a[1] * b[1])

    def _inverse_key(self, a: tuple[Quaternion, int]) -> tuple[Quaternion, int]:
        return (SO3().inverse(Element(SO3(), a[0])).key, a[1])

    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` Haar elements: Haar rotations, half of them times the inversion
        (:func:`~eqcheck.groups.base.balanced_parities`; one more at random when ``n`` is odd), so a
        sample always meets both cosets: an error only under parity (a pseudo-vector declared a
        vector) cannot hide from ``sample(2)``."""
        n = self._check_n(n)
        gen = as_generator(generator)
        rots = SO3().sample(n, generator=gen)
        signs = balanced_parities(n, gen)
        return [Element(self, (r.key, s)) for r, s in zip(rots, signs)]

    def coverage_kinds(self) -> list[tuple[str, Any]]:
        """A proper rotation, an improper element (the inversion's coset) and a rotation part
        outside the cube's symmetries (the quarter turns generate only those 48)."""
        return [("a rotation (parity +1) other than the identity", lambda g: g.parity > 0 and not g.is_identity),
                ("an improper element (parity -1, the inversion's coset)", lambda g: g.parity < 0),
                ("an element outside the cube's 48 symmetries", lambda g: not on_cube(g.matrix))]

    def element(self, *, matrix: Any = None, parity: int = 1, **rotation: Any) -> Element:
        """The element of a 3x3 orthogonal ``matrix=`` (det -1: a rotoreflection), or the rotation
        given as for :meth:`SO3Group.element` (``quaternion=``, ``radians=``/``degrees=`` with
        ``axis=``) times the inversion when ``parity=-1``."""
        if parity not in (1, -1):
            raise InvalidArgument(f"O(3).element(parity=...) must be +1 or -1, got {parity!r}")
        if matrix is not None:
            if rotation:
                raise InvalidArgument(f"O(3).element(matrix=...) takes no other parametrisation, got {sorted(rotation)}")
            m = torch.as_tensor(matrix, dtype=torch.float64).detach().cpu()
            s = -1 if m.shape == (3, 3) and float(torch.linalg.det(m)) < 0 else 1
            try:
                q = matrix_to_quaternion(s * m)
            except InvalidArgument as e:
                raise InvalidArgument(str(e).replace("SO(3)", "O(3)").replace("rotation (orthogonal, det +1)", "orthogonal matrix")) from None
            return Element(self, (q, s * parity))
        return Element(self, (SO3().element(**rotation).key, parity))

    def special_elements(self) -> list[Element]:
        """SO(3)'s special elements (identity, quarter turns about the axes), then each times the inversion."""
        rots = SO3().special_elements()
        return [Element(self, (r.key, s)) for s in (1, -1) for r in rots]

    def rotation_part(self, g: Element) -> Element:
        """The SO(3) element ``q`` of ``g = (q, s)``."""
        return Element(SO3(), self._own(g, "rotation_part").key[0])

    def _from_other(self, g: Element) -> Element | None:
        if isinstance(g.group, SO3Group):
            return Element(self, (g.key, 1))
        if isinstance(g.group, (DihedralGroup, O2Group)):
            m3 = torch.eye(3, dtype=torch.float64)
            m3[:2, :2] = g.matrix
            return self.element(matrix=m3)
        if g.group.matrix_size == 3 and g.group.embeds_into(self) and g.group.is_finite:  # the cube's symmetries
            return self.element(matrix=g.matrix)
        r = g.radians
        if r is None:
            return None
        return Element(self, (SO3().coerce(g).key, 1))

    def embeds_into(self, other: Group) -> bool:
        return other == self

    def _radians(self, g: Element) -> float | None:
        return None if g.key[1] < 0 else Element(SO3(), g.key[0]).radians

    def _parity(self, g: Element) -> int:
        return g.key[1]

    def _quaternion(self, g: Element) -> Quaternion:
        return g.key[0]

    def _matrix(self, g: Element) -> torch.Tensor:
        return g.key[1] * Element(SO3(), g.key[0]).matrix

    def _label(self, g: Element) -> str:
        rot = Element(SO3(), g.key[0])
        text = rot.label[len("SO(3) ("):-1]
        if g.key[1] > 0:
            return f"O(3) ({text})"
        return "O(3) (inversion)" if rot.is_identity else f"O(3) (inversion * {text})"

    def _is_identity(self, g: Element) -> bool:
        return g.key[1] == 1 and Element(SO3(), g.key[0]).is_identity


@functools.cache
def O3() -> O3Group:
    """The group O(3) (cached)."""
    return O3Group()
