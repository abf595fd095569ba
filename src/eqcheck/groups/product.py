"""Direct products ``G_1 x G_2 x ...``: independent symmetries acting on different parts of the data
(rotations of space and permutations of atoms: ``SO(3) x S_n``).

An element is a tuple of factor elements, composed factor by factor:

.. math::  (a_1, a_2)(b_1, b_2) = (a_1 b_1,\\; a_2 b_2),

with the block-diagonal defining matrix ``diag(M_1, M_2)``. Haar sampling samples every factor;
a finite product lists its elements factor-major (identity first). Each factor embeds
(``G_1 -> (g, e)``); :meth:`DirectProduct.factor` projects back.

>>> from eqcheck.groups import SO3, S
>>> G = DirectProduct(SO3(), S(3))
>>> g = G.element(factors=(SO3().element(degrees=90), S(3).element(cycles=[(0, 1)])))
>>> G.name, g.label
('SO(3) x S3', '(90° about z, (0 1))')
"""

from __future__ import annotations

import functools
from typing import Any

import torch

from eqcheck.errors import InvalidArgument, check_type
from eqcheck.groups.base import Element, Group, as_generator

__all__ = ["DirectProductGroup", "DirectProduct"]


def _inner(g: Element) -> str:
    """``'SO(3) (90° about z)'`` -> ``'90° about z'``; permutations keep their cycles: ``'(0 1)'``."""
    from eqcheck.groups.symmetric import SymmetricGroup

    label = g.label
    if isinstance(g.group, SymmetricGroup):
        return label.partition(" ")[2]
    rest = label.partition(" (")[2]
    return rest[:-1] if rest else label


class DirectProductGroup(Group):
    """The direct product of ``factors``; build it with :func:`DirectProduct`."""

    def __init__(self, factors: tuple[Group, ...]):
        self.factors = factors
        self.is_finite = all(f.is_finite for f in factors)
        self.order = None
        if self.is_finite:
            self.order = 1
            for f in factors:
                self.order *= f.order
        self.matrix_size = sum(f.matrix_size for f in factors)
        self.name = " x ".join(f.name for f in factors)

    def __reduce__(self):
        return (DirectProduct, self.factors)

    def components(self, g: Element) -> list[Element]:
        """``g``'s factors, one element of each factor group (``factor(g, i)`` for every ``i``)."""
        return self._els(self._own(g, "components").key)

    def _els(self, key: tuple) -> list[Element]:
        return [Element(f, k) for f, k in zip(self.factors, key)]

    def identity(self) -> Element:
        return Element(self, tuple(f.identity().key for f in self.factors))

    def _compose_keys(self, a: tuple, b: tuple) -> tuple:
        return tuple(f.compose(x, y).key for f, x, y in zip(self.factors, self._els(a), self._els(b)))

    def _inverse_key(self, a: tuple) -> tuple:
        return tuple(f.inverse(x).key for f, x in zip(self.factors, self._els(a)))

    def elements(self) -> list[Element]:
        """Every element (finite factors only), factor-major, identity first."""
        out = [()]
        for f in self.factors:
            out = [k + (g.key,) for k in out for g in f.elements()]
        return [Element(self, k) for k in out]

    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` Haar elements: each factor sampled independently."""
        n = self._check_n(n)
        gen = as_generator(generator)
        cols = [f.sample(n, generator=gen) for f in self.factors]
        return [Element(self, tuple(g.key for g in row)) for row in zip(*cols)]

    def element(self, *, factors: Any = None, index: Any = None, **unknown: Any) -> Element:
        """The element with the given ``factors=(g_1, g_2, ...)`` (each coerced into its factor), or
        ``index=`` into :meth:`elements` (finite products)."""
        if unknown or (factors is None) == (index is None):
            raise InvalidArgument(f"{self.name}.element() needs exactly one of factors=(g_1, ...) or index=, "
                                  f"got {sorted(unknown) or ('both' if factors is not None else 'neither')}")
        if index is not None:
            els = self.elements()
            return els[int(index) % len(els)]
        factors = tuple(factors)
        if len(factors) != len(self.factors):
            raise InvalidArgument(f"{self.name}.element(factors=...) needs {len(self.factors)} elements, one per "
                                  f"factor ({', '.join(f.name for f in self.factors)}), got {len(factors)}")
        return Element(self, tuple(f.coerce(g).key for f, g in zip(self.factors, factors)))

    def factor(self, g: Element, i: int) -> Element:
        """The ``i``-th factor of ``g`` (the projection homomorphism onto ``factors[i]``)."""
        return Element(self.factors[i], self._own(g, "factor").key[i])

    def generators(self) -> list[Element]:
        """Each factor's generators, with the identity in the other factors."""
        ident = self.identity().key
        return [Element(self, ident[:i] + (g.key,) + ident[i + 1:])
                for i, f in enumerate(self.factors) for g in f.generators()]

    def coverage_kinds(self) -> list[tuple[str, Any]]:
        """Each factor's kinds, read on that factor of an element (finite factors: a non-identity
        element there)."""
        kinds = []
        for i, f in enumerate(self.factors):
            own = f.coverage_kinds() if not f.is_finite else [("an element other than the identity",
                                                                 lambda h: not h.is_identity)]
            for words, pred in own:
                kinds.append((f"{f.name}: {words}", lambda g, i=i, pred=pred: pred(self.factor(g, i))))
        return kinds

    def special_elements(self) -> list[Element]:
        """Each factor's special elements with the identity elsewhere (the identity once)."""
        out, seen = [], set()
        ident = self.identity().key
        for i, f in enumerate(self.factors):
            for g in f.special_elements():
                key = ident[:i] + (g.key,) + ident[i + 1:]
                if key not in seen:
                    seen.add(key)
                    out.append(Element(self, key))
        return out

    def _from_other(self, g: Element) -> Element | None:
        if isinstance(g.group, DirectProductGroup) and len(g.group.factors) == len(self.factors):
            try:
                return Element(self, tuple(f.coerce(h).key for f, h in zip(self.factors, g.group.components(g))))
            except InvalidArgument:
                return None
        ident = self.identity().key
        for i, f in enumerate(self.factors):
            if g.group.embeds_into(f):
                return Element(self, ident[:i] + (f.coerce(g).key,) + ident[i + 1:])
        return None

    def embeds_into(self, other: Group) -> bool:
        return other == self or (isinstance(other, DirectProductGroup) and len(other.factors) == len(self.factors)
                                 and all(a.embeds_into(b) for a, b in zip(self.factors, other.factors)))

    def _parity(self, g: Element) -> int:
        p = 1
        for h in self._els(g.key):
            p *= h.parity
        return p

    def _translation(self, g: Element) -> torch.Tensor | None:
        ts = [h.translation for h in self._els(g.key) if h.translation is not None]
        return ts[0] if len(ts) == 1 else None

    def _matrix(self, g: Element) -> torch.Tensor:
        return torch.block_diag(*[h.matrix for h in self._els(g.key)])

    def _label(self, g: Element) -> str:
        return "(" + ", ".join(_inner(h) for h in self._els(g.key)) + ")"

    def _is_identity(self, g: Element) -> bool:
        return all(h.is_identity for h in self._els(g.key))


@functools.cache
def _product(factors: tuple[Group, ...]) -> DirectProductGroup:
    return DirectProductGroup(factors)


def DirectProduct(*factors: Group) -> DirectProductGroup:
    """``factors[0] x factors[1] x ...`` (at least two groups; nested products are flattened; cached)."""
    flat: list[Group] = []
    for f in factors:
        check_type(f, Group, "DirectProduct factor")
        flat += list(f.factors) if isinstance(f, DirectProductGroup) else [f]
    if len(flat) < 2:
        raise InvalidArgument(f"DirectProduct needs at least two groups, got {len(flat)}")
    return _product(tuple(flat))
