"""Which group elements a check measures.

By default every element of a finite group of at most :data:`FULL_ENUMERATION` elements (``C_N``:
all N); for a larger finite group (S7's 5040) its special elements, a generating set and
``n_samples`` seeded samples; for a continuous group its special elements (identity, multiples of
90 degrees; O(3) also the inversion and each of them times it) followed by ``n_samples`` Haar
samples drawn with a seed, so a check is repeatable. :func:`describe_elements` says which of these
a check used; ``elements=list(G.elements())`` still enumerates a finite group in full.

**Coverage.** Elements that pass prove the identity on the subgroup they generate (``f(ab x) = a
f(b x) = ab f(x)``), so :func:`coverage` reports, for a finite group, which of its generators lie in
the subgroup the informative checked elements generate (and that subgroup's order), and for a
continuous group which of its :meth:`coverage kinds <eqcheck.groups.base.Group.coverage_kinds>`
(O(3): a rotation and an improper element) the checked elements include. A user's list may hold elements (carried into the action's group
by the canonical embeddings) or, for a finite group of order N, integer indices ``0 <= k < N``.
An index outside that range is refused rather than wrapped: ``elements=[7, -1, 4]`` on C4 would
silently be ``C4[3], C4[3], C4[0]``, checking less than the caller believes.

>>> from eqcheck.groups import C
>>> [g.label for g in choose_elements(C(4), [0, 2], n_samples=0, seed=0)]
['C4[0] (0°)', 'C4[2] (180°)']
"""

from __future__ import annotations

import numbers
from typing import Any

import torch

from eqcheck.errors import EqcheckError, InvalidArgument
from eqcheck.groups.generators import closure

__all__ = ["default_elements", "choose_elements", "describe_elements", "coverage", "FULL_ENUMERATION"]

#: Finite groups up to this order are checked at every element by default; larger ones at their
#: special elements, a generating set and seeded samples (S7 has 5040 elements).
FULL_ENUMERATION = 100


def _unique(elements: list[Any]) -> list[Any]:
    out, seen = [], set()
    for g in elements:
        if g not in seen:
            seen.add(g)
            out.append(g)
    return out


def default_elements(group: Any, n_samples: int = 8, seed: int = 0) -> list[Any]:
    """All elements of a finite group of at most :data:`FULL_ENUMERATION` elements; else the group's
    special elements (identity, 90-degree multiples, ...), its generators (finite groups) and
    ``n_samples`` samples drawn with ``seed`` (duplicates dropped)."""
    if group.is_finite and group.order <= FULL_ENUMERATION:
        return list(group.elements())
    gen = torch.Generator().manual_seed(seed)
    return _unique(list(group.special_elements()) + list(group.generators())
                   + list(group.sample(n_samples, generator=gen)))


def describe_elements(group: Any, elements: Any, n_samples: int, chosen: list[Any]) -> str:
    """Words for which elements a check used: ``"all 8 elements of C8"``, ``"16 default elements of
    S7 (5040): special, generators and 8 seeded samples"``, ``"3 given elements"``."""
    if elements is not None:
        return f"{len(chosen)} given element{'s' if len(chosen) != 1 else ''}"
    if group.is_finite and group.order <= FULL_ENUMERATION:
        return f"all {len(chosen)} elements of {group.name}"
    size = f" ({group.order})" if group.is_finite else ""
    gens = " generators," if group.is_finite else ""
    return f"{len(chosen)} default elements of {group.name}{size}: special,{gens} {n_samples} seeded samples"


def coverage(group: Any, elements: list[Any]) -> tuple[list[dict[str, Any]], int | None]:
    """What the ``elements`` (the informative ones of a check) cover of ``group``: a list of
    ``{"label", "covered"}`` (finite group: each generator, covered when it lies in the subgroup
    the elements generate; continuous group: each coverage kind, covered when an element is of
    that kind), and the order of the generated subgroup (finite groups up to
    :data:`eqcheck.groups.generators.CLOSURE_LIMIT` elements; else None)."""
    if group.is_finite:
        sub = closure(group, elements)
        keys = {g.key for g in elements}
        return ([{"label": g.label, "covered": (g.key in sub) if sub is not None else g.key in keys}
                 for g in group.generators()], None if sub is None else len(sub))
    return [{"label": words, "covered": any(pred(g) for g in elements)} for words, pred in group.coverage_kinds()], None


def _index(group: Any, i: int, k: int) -> Any:
    if not group.is_finite:
        raise InvalidArgument(
            f"elements[{i}]={k}: an integer names an element of a finite group by index, but "
            f"{group.name} is infinite; pass {group.name}.element(radians=...) instead"
        )
    order = group.order if isinstance(getattr(group, "order", None), int) else len(group.elements())
    if not 0 <= k < order:
        raise InvalidArgument(
            f"elements[{i}]={k}: expected an index 0 <= k < {order} of {group.name}, got {k}, which would "
            f"wrap to {group.name}[{k % order}]; pass {k % order} if that is the element you mean, or "
            f"elements=[k % {order} for k in ...] to wrap on purpose"
        )
    return group.element(index=k)


def choose_elements(group: Any, elements: Any, n_samples: int, seed: int) -> list[Any]:
    """The elements to check: :func:`default_elements` when ``elements`` is None, else the given
    element(s) or indices, validated (:class:`~eqcheck.errors.InvalidArgument` naming the bad one)."""
    if elements is None:
        return default_elements(group, n_samples, seed)
    if not isinstance(elements, (list, tuple)):
        elements = [elements]
    out = []
    for i, g in enumerate(elements):
        if isinstance(g, numbers.Integral) and not isinstance(g, bool):
            g = _index(group, i, int(g))
        try:
            out.append(group.coerce(g))
        except EqcheckError as e:
            raise InvalidArgument(f"elements[{i}]: {e}") from None
    if not out:
        raise InvalidArgument("elements is empty: pass None (the default set) or at least one element")
    return out
