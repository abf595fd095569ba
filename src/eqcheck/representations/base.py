"""Group representations as dense float64 torch matrices.

A representation ``rho`` of a group ``G`` on ``R^dim`` is a homomorphism into the orthogonal
matrices:

.. math::  \\rho(ab) = \\rho(a)\\,\\rho(b), \\qquad \\rho(a)^\\top \\rho(a) = I_{dim}.

``rho(g)`` returns a new float64 CPU tensor of shape ``(dim, dim)``. Elements of a subgroup are
accepted through the canonical embedding (``C_N -> SO(2) -> SO(3)``, ``theta -> R(theta) ->
Rz(theta)``), so a C8 element can be fed to an SO(3) representation.

Building blocks (all orthogonal):

* :func:`trivial` ``(G)``: ``rho(g) = [[1]]``;
* :func:`regular` ``(G)``, finite G: the permutation ``rho(g) e_h = e_{gh}``; for C_N,
  ``rho(k)[i, j] = 1`` iff ``i = j + k mod N``, escnn's ``regular_repr`` channel order;
* :func:`~eqcheck.representations.irrep` ``(G, k)`` (in :mod:`.irreps`): C_N / SO(2) frequency k: ``[[1]]`` for k = 0, ``R(k theta)`` for
  0 < k (< N/2 for C_N), ``[[cos(pi index)]]`` for k = N/2 (N even), escnn's ``irrep(k)``;
  SO(3): ``l = 0`` trivial, ``l = 1`` the vector representation, ``l >= 2`` real Wigner-D; O(3),
  D_N, O(2): with parity;
* :func:`vector` ``(G)``: the defining representation (``g.matrix``);
* ``a + b`` (:func:`direct_sum`, block diagonal), ``n * a`` (``n`` copies), :func:`tensor`
  (Kronecker product).

>>> from eqcheck.groups import C
>>> rho = 2 * trivial(C(8)) + regular(C(8))
>>> rho.dim, rho.name
(10, '2*trivial+regular')
>>> rho(C(8).element(index=2)).shape
torch.Size([10, 10])
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from eqcheck.errors import InvalidArgument, check_int, check_positive_int, check_type
from eqcheck.groups import (
    CyclicGroup,
    DihedralGroup,
    Element,
    EuclideanGroup,
    Group,
    O2Group,
    O3Group,
    SO2Group,
    SO3Group,
)

__all__ = ["Representation", "trivial", "regular", "vector", "direct_sum", "tensor", "renamed"]


class Representation:
    """A representation ``rho`` of ``group`` on ``R^dim``; ``rho(g)`` is a ``(dim, dim)`` float64 tensor.

    **Arguments:**

    - ``group``: the :class:`~eqcheck.groups.Group` represented.
    - ``dim``: the dimension of the representation space.
    - ``matrix``: a function from an element of ``group`` to its ``(dim, dim)`` matrix.
    - ``name``: short text, e.g. ``"regular"``, ``"4*irrep(1)"``.
    - ``parts``: the summands ``[(multiplicity, representation), ...]`` of a direct sum (for names
      and for :meth:`describe`); ``None`` for an elementary representation.
    """

    def __init__(
        self,
        group: Group,
        dim: int,
        matrix: Callable[[Element], torch.Tensor],
        name: str,
        parts: list[tuple[int, "Representation"]] | None = None,
    ):
        check_type(group, Group, "group")
        self.group = group
        self.dim = check_positive_int(dim, "dim")
        self._matrix = matrix
        self.name = name
        self.parts = parts

    def __call__(self, g: Element) -> torch.Tensor:
        """``rho(g)``: a new float64 CPU tensor of shape ``(dim, dim)``."""
        g = self.group.coerce(g)
        m = self._matrix(g)
        return m.to(torch.float64).clone()

    def character(self, g: Element) -> float:
        """The trace of ``rho(g)``."""
        return float(torch.trace(self(g)))

    def __add__(self, other: "Representation") -> "Representation":
        return direct_sum(self, other)

    def __rmul__(self, n: int) -> "Representation":
        n = check_positive_int(n, "multiplicity")
        return direct_sum(*([self] * n))

    def __mul__(self, n: int) -> "Representation":
        if isinstance(n, Representation):
            raise InvalidArgument("use eqcheck.representations.tensor(a, b) for tensor products; a * b is ambiguous")
        return self.__rmul__(n)

    def flat_parts(self) -> list["Representation"]:
        """The elementary summands in order (a representation that is not a sum: ``[self]``)."""
        if self.parts is None:
            return [self]
        out: list[Representation] = []
        for mult, rep in self.parts:
            out += rep.flat_parts() * mult
        return out

    def describe(self) -> str:
        """The summands with their multiplicities and dimensions, e.g.
        ``"4 regular (dim 8) of C8"``, for error messages."""
        runs: list[list] = []
        for rep in self.flat_parts():
            if runs and runs[-1][1].name == rep.name:
                runs[-1][0] += 1
            else:
                runs.append([1, rep])
        text = " + ".join(f"{n} {rep.name} (dim {rep.dim})" for n, rep in runs)
        return f"{text} of {self.group.name}"

    def __str__(self) -> str:
        """``"<group>: <summands>"``, e.g. ``"C8: 2*trivial+irrep(1)+regular"``; parsed back by
        :func:`eqcheck.parse_rep` (``parse_rep(str(rep))`` has the same matrices)."""
        return f"{self.group.name}: {self.name}"

    def __repr__(self) -> str:
        return f"<Representation {self.name} of {self.group.name}, dim {self.dim}>"


def _summand_name(mult: int, rep: Representation) -> str:
    inner = rep.name if rep.parts is None else f"({rep.name})"
    return inner if mult == 1 else f"{mult}*{inner}"


def direct_sum(*reps: Representation) -> Representation:
    """The block-diagonal direct sum ``rho_1 + rho_2 + ...`` (all of the same group)."""
    if not reps:
        raise InvalidArgument("direct_sum needs at least one representation, got none")
    for r in reps:
        check_type(r, Representation, "direct_sum argument")
        if r.group != reps[0].group:
            raise InvalidArgument(
                f"direct_sum: all representations must be of one group, got {reps[0].group.name} "
                f"({reps[0].name}) and {r.group.name} ({r.name})"
            )
    flat: list[Representation] = []
    for r in reps:
        flat += [p for m, p in r.parts for _ in range(m)] if r.parts is not None else [r]
    parts: list[tuple[int, Representation]] = []
    for r in flat:
        if parts and parts[-1][1] is r:
            parts[-1] = (parts[-1][0] + 1, r)
        else:
            parts.append((1, r))

    def matrix(g: Element) -> torch.Tensor:
        return torch.block_diag(*[r(g) for r in flat])

    name = "+".join(_summand_name(m, r) for m, r in parts)
    return Representation(reps[0].group, sum(r.dim for r in flat), matrix, name, parts)


def tensor(a: Representation, b: Representation) -> Representation:
    """The tensor product: ``rho(g) = kron(rho_a(g), rho_b(g))`` (row-major, ``a`` outer)."""
    check_type(a, Representation, "a")
    check_type(b, Representation, "b")
    if a.group != b.group:
        raise InvalidArgument(f"tensor: representations of different groups {a.group.name} and {b.group.name}")
    return Representation(a.group, a.dim * b.dim, lambda g: torch.kron(a(g), b(g)), f"({a.name})x({b.name})")


def trivial(group: Group) -> Representation:
    """The trivial representation: ``rho(g) = [[1]]`` for every g."""
    check_type(group, Group, "group")
    return Representation(group, 1, lambda g: torch.ones(1, 1, dtype=torch.float64), "trivial")


def regular(group: Group) -> Representation:
    """The regular representation of a finite group: ``rho(g) e_h = e_{gh}`` (escnn's order).

    Basis vectors are indexed by ``group.elements()``; ``rho(g)[i, j] = 1`` iff
    ``elements[i] == g * elements[j]``.
    """
    check_type(group, Group, "group")
    if not group.is_finite:
        raise InvalidArgument(
            f"regular(group) needs a finite group, got {group.name}; use irreps (irrep(G, k)) for "
            f"continuous groups"
        )
    elements = group.elements()
    position = {h: i for i, h in enumerate(elements)}
    n = len(elements)

    def matrix(g: Element) -> torch.Tensor:
        m = torch.zeros(n, n, dtype=torch.float64)
        for j, h in enumerate(elements):
            m[position[group.compose(g, h)], j] = 1.0
        return m

    return Representation(group, n, matrix, "regular")


def vector(group: Group) -> Representation:
    """The defining representation ``rho(g) = g.matrix`` (2x2 ``R(theta)``, 3x3, the ``n x n``
    permutation matrix of S_n); for E(n) its linear part ``R`` (vectors ignore translations)."""
    check_type(group, Group, "group")
    if isinstance(group, EuclideanGroup):
        return Representation(group, group.n, lambda g: group.rotation_part(g).matrix, "vector")
    return Representation(group, group.matrix_size, lambda g: g.matrix, "vector")


def renamed(rep: Representation, name: str) -> Representation:
    """``rep`` under another name (the same matrices)."""
    return Representation(rep.group, rep.dim, rep._matrix, name)
