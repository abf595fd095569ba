"""The trivial action ``g.x = x`` (invariance): :class:`Trivial`.

An invariant function satisfies ``f(rho_in(g) x) = f(x)``; check it with ``Trivial(group)`` as
the output action. Any data is accepted and returned unchanged (the same object: the action is
pure and never modifies it).

>>> import torch
>>> from eqcheck.groups import SO3
>>> x = torch.ones(2, 3)
>>> Trivial(SO3())(SO3().sample(1, generator=0)[0], x) is x
True
"""

from __future__ import annotations

from typing import Any

from eqcheck.actions.base import Action
from eqcheck.groups import Element, Group

__all__ = ["Trivial"]


class Trivial(Action):
    """Every element of ``group`` acts as the identity."""

    always_exact = True

    def __init__(self, group: Group):
        super().__init__(group)
        self.name = f"Trivial({group.name})"

    def validate(self, x: Any) -> None:
        return None

    def apply(self, g: Element, x: Any) -> Any:
        return x
