"""Finite groups of 3x3 orthogonal matrices: the 24 rotations of the cube (the octahedral group,
escnn's ``octaOnR3``) and the 48 with the inversion (``fullOctaOnR3``).

A :class:`MatrixGroup` is the closure of its generators under matrix products; element ``i`` is
the ``i``-th matrix of that closure (identity first), and composition is read from the Cayley
table built once (``compose(a, b) = c`` iff ``M_a M_b = M_c``, matched to 1e-9), so the group law
is exact. The cube rotations are the signed permutation matrices of determinant +1: on a cubic
voxel grid they permute voxels exactly (:mod:`eqcheck.actions.voxel`).

>>> G = Octahedral()
>>> G.order, G.elements()[0].is_identity, Octahedral(reflections=True).order
(24, True, 48)
>>> (G.element(index=5) * G.element(index=5).inverse()).is_identity
True
"""

from __future__ import annotations

import functools
import itertools
from typing import Any

import torch

from eqcheck.errors import InvalidArgument, check_int
from eqcheck.groups.base import Element, Group, as_generator, one_parametrisation
from eqcheck.groups.o3 import O3

__all__ = ["MatrixGroup", "Octahedral"]


def _round_key(m: torch.Tensor) -> tuple:
    return tuple(round(float(v), 9) + 0.0 for v in m.reshape(-1))


class MatrixGroup(Group):
    """A finite group given by its orthogonal matrices (closed under products), identity first."""

    is_finite = True
    matrix_size = 3

    def __init__(self, name: str, matrices: list[torch.Tensor], parent: str):
        self.name = name
        self.parent = parent  # "SO(3)" or "O(3)": the group it embeds into
        self._mats = [m.to(torch.float64) for m in matrices]
        self.order = len(self._mats)
        self._index = {_round_key(m): i for i, m in enumerate(self._mats)}
        if len(self._index) != self.order:
            raise InvalidArgument(f"{name}: the matrices are not distinct")
        self._table = [[self._lookup(a @ b) for b in self._mats] for a in self._mats]
        self._inv = [row.index(0) for row in self._table]

    def _lookup(self, m: torch.Tensor) -> int | None:
        i = self._index.get(_round_key(m))
        if i is None:
            raise InvalidArgument(f"{self.name}: a product of its matrices is not one of them (not a group)")
        return i

    def index_of_matrix(self, m: Any) -> int | None:
        """The index of the element with matrix ``m`` (to 1e-9), or ``None``."""
        return self._index.get(_round_key(torch.as_tensor(m, dtype=torch.float64)))

    def identity(self) -> Element:
        return Element(self, 0)

    def _compose_keys(self, a: int, b: int) -> int:
        return self._table[a][b]

    def _inverse_key(self, a: int) -> int:
        return self._inv[a]

    def elements(self) -> list[Element]:
        return [Element(self, i) for i in range(self.order)]

    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` elements drawn uniformly, with replacement."""
        n = self._check_n(n)
        return [Element(self, int(i)) for i in torch.randint(0, self.order, (n,), generator=as_generator(generator))]

    def element(self, *, index: Any = None, matrix: Any = None, **unknown: Any) -> Element:
        """Element ``index=`` (in :meth:`elements` order) or the element of ``matrix=``."""
        kind, value = one_parametrisation(self.name, ("index", "matrix"), dict(index=index, matrix=matrix, **unknown))
        if kind == "index":
            return Element(self, check_int(value, "index") % self.order)
        i = self.index_of_matrix(value)
        if i is None:
            raise InvalidArgument(f"{self.name}.element(matrix=...): that matrix is not one of the {self.order} elements")
        return Element(self, i)

    def special_elements(self) -> list[Element]:
        return self.elements()

    def _from_other(self, g: Element) -> Element | None:
        if g.group.matrix_size != 3:
            return None
        i = self.index_of_matrix(g.matrix)
        return None if i is None else Element(self, i)

    def embeds_into(self, other: Group) -> bool:
        return other == self or other.name in (self.parent, "O(3)")

    def _parity(self, g: Element) -> int:
        return 1 if float(torch.linalg.det(self._mats[g.key])) > 0 else -1

    def _matrix(self, g: Element) -> torch.Tensor:
        return self._mats[g.key].clone()

    def _label(self, g: Element) -> str:
        inner = O3().element(matrix=self._mats[g.key]).label[len("O(3) ("):-1]
        return f"{self.name}[{g.key}] ({inner})"

    def _is_identity(self, g: Element) -> bool:
        return g.key == 0

    def __reduce__(self):
        if self.name in ("Octahedral", "FullOctahedral"):
            return (Octahedral, (self.name == "FullOctahedral",))
        return (MatrixGroup, (self.name, self._mats, self.parent))


def _signed_permutations(det: int | None) -> list[torch.Tensor]:
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = torch.zeros(3, 3, dtype=torch.float64)
            for i, p in enumerate(perm):
                m[i, p] = signs[i]
            if det is None or round(float(torch.linalg.det(m))) == det:
                out.append(m)
    out.sort(key=lambda m: (0 if torch.equal(m, torch.eye(3, dtype=torch.float64)) else 1))
    return out


def Octahedral(reflections: bool = False) -> MatrixGroup:
    """The 24 rotations of the cube (``"Octahedral"``), or with ``reflections=True`` all 48 of its
    symmetries, rotations times the inversion (``"FullOctahedral"``); cached."""
    return _octahedral(bool(reflections))


@functools.cache
def _octahedral(reflections: bool) -> MatrixGroup:
    if reflections:
        return MatrixGroup("FullOctahedral", _signed_permutations(None), "O(3)")
    return MatrixGroup("Octahedral", _signed_permutations(1), "SO(3)")
