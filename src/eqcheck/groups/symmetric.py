"""The symmetric group S_n: the permutations of ``n`` objects (nodes of a graph, atoms).

An element is a tuple ``p`` with ``p[i]`` the image of ``i``. ``compose(a, b) = a o b`` ("a after
b"): ``(ab)[i] = a[b[i]]``; the matrix is the permutation matrix ``P[p[j], j] = 1`` (so
``P_{ab} = P_a P_b``, and ``P e_j = e_{p(j)}``). On data with a node axis, ``p`` moves node ``j`` to
position ``p(j)``: ``(p.x)[p[j]] = x[j]``, i.e. ``(p.x)[i] = x[p^{-1}(i)]``.

The Haar measure is uniform over the ``n!`` permutations (``torch.randperm``). ``elements()``
lists them in lexicographic order (identity first) for ``n <= 7``; larger groups are sampled.
``parity`` is the sign of the permutation.

>>> G = S(4)
>>> G.element(cycles=[(0, 1, 2)]).label, G.element(perm=(1, 0, 2, 3)).parity
('S4 (0 1 2)', -1)
>>> (G.element(perm=(1, 2, 0, 3)) * G.element(perm=(1, 0, 2, 3))).key
(2, 1, 0, 3)
"""

from __future__ import annotations

import functools
import itertools
import math
from typing import Any

import torch

from eqcheck.errors import EqcheckError, InvalidArgument, check_int, check_positive_int
from eqcheck.groups.base import Element, Group, as_generator, one_parametrisation

__all__ = ["SymmetricGroup", "S", "MAX_LISTED"]

#: ``elements()`` lists S_n only up to this n (7! = 5040 elements).
MAX_LISTED = 7


class SymmetricGroup(Group):
    """S_n; build it with :func:`S`."""

    is_finite = True

    def __init__(self, n: int):
        self.n = n
        self.order = math.factorial(n)
        self.matrix_size = n
        self.name = f"S{n}"

    def __reduce__(self):
        return (S, (self.n,))

    def identity(self) -> Element:
        return Element(self, tuple(range(self.n)))

    def _compose_keys(self, a: tuple[int, ...], b: tuple[int, ...]) -> tuple[int, ...]:
        return tuple(map(a.__getitem__, b))

    def _inverse_key(self, a: tuple[int, ...]) -> tuple[int, ...]:
        inv = [0] * self.n
        for i, ai in enumerate(a):
            inv[ai] = i
        return tuple(inv)

    def elements(self) -> list[Element]:
        """All ``n!`` permutations in lexicographic order, identity first (``n <= 7``)."""
        if self.n > MAX_LISTED:
            raise EqcheckError(
                f"{self.name} has {self.order} elements, too many to list (at most S{MAX_LISTED}); pass "
                f"elements={self.name}.sample(8) (or {self.name}.special_elements()) to the check")
        return [Element(self, p) for p in itertools.permutations(range(self.n))]

    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` uniform random permutations (``torch.randperm``)."""
        n = self._check_n(n)
        gen = as_generator(generator)
        return [Element(self, tuple(int(i) for i in torch.randperm(self.n, generator=gen))) for _ in range(n)]

    def element(self, *, perm: Any = None, cycles: Any = None, index: Any = None, **unknown: Any) -> Element:
        """The permutation given as images ``perm=(p[0], ..., p[n-1])``, as disjoint ``cycles=[(0, 1, 2), ...]``
        (``i -> next in its cycle``), or by ``index=`` in the lexicographic list (``n <= 7``)."""
        kind, value = one_parametrisation(self.name, ("perm", "cycles", "index"),
                                          dict(perm=perm, cycles=cycles, index=index, **unknown))
        if kind == "index":
            return self.elements()[check_int(value, "index") % self.order]
        if kind == "cycles":
            p = list(range(self.n))
            seen: set[int] = set()
            for cyc in value:
                cyc = [check_int(c, "cycle entry") for c in cyc]
                if any(c < 0 or c >= self.n or c in seen for c in cyc):
                    raise InvalidArgument(f"{self.name}.element(cycles={value!r}): entries must be distinct and in 0..{self.n - 1}")
                seen.update(cyc)
                for i, c in enumerate(cyc):
                    p[c] = cyc[(i + 1) % len(cyc)]
            return Element(self, tuple(p))
        try:
            p = tuple(int(i) for i in value)
        except (TypeError, ValueError) as exc:
            raise InvalidArgument(f"{self.name}.element(perm=...) expects {self.n} integers, got {value!r}") from exc
        if sorted(p) != list(range(self.n)):
            raise InvalidArgument(
                f"{self.name}.element(perm={value!r}) is not a permutation of 0..{self.n - 1}; give each index once")
        return Element(self, p)

    def generators(self) -> list[Element]:
        """The transposition (0 1) and the n-cycle (0 1 ... n-1) generate S_n."""
        if self.n < 2:
            return []
        if self.n == 2:
            return [self.element(cycles=[(0, 1)])]
        return [self.element(cycles=[(0, 1)]), self.element(cycles=[tuple(range(self.n))])]

    def special_elements(self) -> list[Element]:
        """The identity, the transposition (0 1), the n-cycle and the reversal."""
        out = [self.identity()]
        if self.n >= 2:
            out += [self.element(cycles=[(0, 1)]), self.element(cycles=[tuple(range(self.n))]),
                    Element(self, tuple(reversed(range(self.n))))]
        seen, unique = set(), []
        for g in out:
            if g not in seen:
                seen.add(g)
                unique.append(g)
        return unique

    def _from_other(self, g: Element) -> Element | None:
        if isinstance(g.group, SymmetricGroup) and g.group.n <= self.n:
            return Element(self, g.key + tuple(range(g.group.n, self.n)))
        return None

    def embeds_into(self, other: Group) -> bool:
        return isinstance(other, SymmetricGroup) and other.n >= self.n

    def cycles(self, g: Element) -> list[tuple[int, ...]]:
        """The non-trivial cycles of ``g``, each starting at its smallest entry."""
        p, seen, out = self._own(g, "cycles").key, set(), []
        for i in range(self.n):
            if i in seen or p[i] == i:
                continue
            cyc, j = [], i
            while j not in seen:
                seen.add(j)
                cyc.append(j)
                j = p[j]
            out.append(tuple(cyc))
        return out

    def _parity(self, g: Element) -> int:
        return -1 if sum(len(c) - 1 for c in self.cycles(g)) % 2 else 1

    def _matrix(self, g: Element) -> torch.Tensor:
        m = torch.zeros(self.n, self.n, dtype=torch.float64)
        m[list(g.key), list(range(self.n))] = 1.0
        return m

    def _label(self, g: Element) -> str:
        cyc = self.cycles(g)
        if len(cyc) > 6 or self.n > 24:
            moved = sum(len(c) for c in cyc)
            return f"{self.name} ({moved} of {self.n} moved, {len(cyc)} cycles)"
        return f"{self.name} " + ("".join("(" + " ".join(map(str, c)) + ")" for c in cyc) or "()")

    def _is_identity(self, g: Element) -> bool:
        return g.key == tuple(range(self.n))


@functools.cache
def _symmetric(n: int) -> SymmetricGroup:
    return SymmetricGroup(n)


def S(n: int) -> SymmetricGroup:
    """The symmetric group on ``n >= 1`` objects (cached)."""
    return _symmetric(check_positive_int(n, "n"))
