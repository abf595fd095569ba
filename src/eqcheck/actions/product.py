"""Actions of direct products: one action per factor, applied together: :class:`ProductAction`.

For ``G = G_1 x ... x G_k`` and actions ``A_i`` of ``G_i`` on the same data (on different
axes, so that they commute), the element ``(g_1, ..., g_k)`` acts by

.. math::  (g_1, \\dots, g_k).x = A_1(g_1, A_2(g_2, \\dots A_k(g_k, x))),

e.g. molecules under ``E(3) x S_n``: positions ``(n, 3)`` rotated, translated and permuted. The
element is exact iff every factor acts exactly.

>>> import torch
>>> from eqcheck.groups import S, SO3
>>> from eqcheck.actions.permutation import NodePermutation
>>> from eqcheck.actions.translation import Positions
>>> act = ProductAction(Positions(SO3()), NodePermutation(S(4)))
>>> act.group.name, act(act.group.identity(), torch.ones(4, 3)).shape
('SO(3) x S4', torch.Size([4, 3]))
"""

from __future__ import annotations

from typing import Any

from eqcheck.actions.base import Action
from eqcheck.errors import InvalidArgument, check_type
from eqcheck.groups import DirectProduct, DirectProductGroup, Element

__all__ = ["ProductAction"]


class ProductAction(Action):
    """The action of ``DirectProduct(a.group, b.group, ...)`` applying every factor's action."""

    def __init__(self, *actions: Action, group: DirectProductGroup | None = None):
        if len(actions) < 2:
            raise InvalidArgument(f"ProductAction needs at least two actions, got {len(actions)}")
        for i, a in enumerate(actions):
            check_type(a, Action, f"ProductAction argument {i}")
        group = DirectProduct(*(a.group for a in actions)) if group is None else group
        check_type(group, DirectProductGroup, "group")
        if len(group.factors) != len(actions):
            raise InvalidArgument(f"ProductAction: {group.name} has {len(group.factors)} factors, got {len(actions)} actions")
        super().__init__(group)
        self.actions = actions
        self.always_exact = all(a.always_exact for a in actions)
        self.name = "ProductAction(" + ", ".join(a.name for a in actions) + ")"

    def is_exact(self, g: Element) -> bool:
        g = self.group.coerce(g)
        return all(a.is_exact(self.group.factor(g, i)) for i, a in enumerate(self.actions))

    def validate(self, x: Any) -> None:
        for a in self.actions:
            a.validate(x)

    def apply(self, g: Element, x: Any) -> Any:
        for i in reversed(range(len(self.actions))):
            x = self.actions[i](self.group.factor(g, i), x)
        return x

    def mask(self, y: Any) -> Any:
        for a in self.actions:
            y = a.mask(y)
        return y
