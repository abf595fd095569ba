"""Actions on tuples: :class:`Pair` acts componentwise, ``g.(x_1, x_2) = (g.x_1, g.x_2)``.

Used for models with several inputs or outputs (an image and its camera-frame mesh). The pair is
exact for ``g`` iff every component is; its :meth:`~Pair.mask` masks every component.

>>> import torch
>>> from eqcheck.groups import C
>>> from eqcheck.actions.image import ImageRotation
>>> from eqcheck.actions.points import PointsRotation
>>> pair = Pair(ImageRotation(C(8)), PointsRotation(C(8)))
>>> pair.is_exact(C(8).element(index=2)), pair.is_exact(C(8).element(index=1))
(True, False)
"""

from __future__ import annotations

from typing import Any

from eqcheck.actions.base import Action
from eqcheck.errors import InvalidArgument, ShapeMismatch, check_type
from eqcheck.groups import Element

__all__ = ["Pair"]


class Pair(Action):
    """The componentwise action of two (or more) actions of one group on a tuple (a representation's
    text, ``"O(3): 1o"``, stands for its :class:`~eqcheck.actions.RepAction`)."""

    def __init__(self, a: Action, b: Action, *more: Action):
        from eqcheck.actions.reps import text_action  # reps builds Pairs itself

        actions = tuple(text_action(act, f"Pair argument {i}") for i, act in enumerate((a, b, *more)))
        for i, act in enumerate(actions):
            check_type(act, Action, f"Pair argument {i}")
        a = actions[0]
        group = a.group
        for act in actions[1:]:
            if act.group != group:
                if act.group.embeds_into(group):
                    continue
                raise InvalidArgument(
                    f"Pair: all actions must share one group, got {a.name} of {group.name} and {act.name} "
                    f"of {act.group.name}; build them with the same group"
                )
        super().__init__(group)
        self.actions = actions
        self.always_exact = all(act.always_exact for act in actions)
        self.name = "Pair(" + ", ".join(act.name for act in actions) + ")"

    def is_exact(self, g: Element) -> bool:
        g = self.group.coerce(g)
        return all(act.is_exact(g) for act in self.actions)

    def validate(self, x: Any) -> None:
        if not isinstance(x, (tuple, list)):
            raise InvalidArgument(f"{self.name}: expected a tuple of {len(self.actions)} items, got {type(x).__name__}")
        if len(x) != len(self.actions):
            raise ShapeMismatch(f"{self.name}: expected a tuple of {len(self.actions)} items, got {len(x)}")
        for act, item in zip(self.actions, x):
            act.validate(item)

    def apply(self, g: Element, x: Any) -> tuple:
        return tuple(act(g, item) for act, item in zip(self.actions, x))

    def mask(self, y: Any) -> tuple:
        return tuple(act.mask(item) for act, item in zip(self.actions, y))
