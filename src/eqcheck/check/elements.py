"""Which group elements a check measures.

By default every element of a finite group (``C_N``: all N), and for a continuous group its special
elements (identity, multiples of 90 degrees) followed by ``n_samples`` Haar samples drawn with a
seed, so a check is repeatable. A user's list may hold elements (carried into the action's group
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

__all__ = ["default_elements", "choose_elements"]


def default_elements(group: Any, n_samples: int = 8, seed: int = 0) -> list[Any]:
    """All elements of a finite group; else the group's special elements (identity, 90-degree
    multiples, ...) followed by ``n_samples`` Haar samples drawn with ``seed`` (duplicates dropped)."""
    if group.is_finite:
        return list(group.elements())
    gen = torch.Generator().manual_seed(seed)
    out, seen = [], set()
    for g in list(group.special_elements()) + list(group.sample(n_samples, generator=gen)):
        if g not in seen:
            seen.add(g)
            out.append(g)
    return out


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
