"""Actions on structured data, one action per field: :class:`Structured`.

A molecule or a graph is rarely one tensor. Its positions turn (and move under translations),
its node features transform by irreps, its energy is invariant and its forces turn like vectors.
``Structured`` acts field by field on a mapping, a named tuple or a dataclass:

.. math::  g.(x_1, \\dots, x_k) = (g.x_1, \\dots, g.x_k),

which is an action because each field's is (``e.x = x``, ``g.(h.x) = (gh).x`` field by field).
The result has the type of the data (a dict stays a dict, a dataclass is rebuilt with
``dataclasses.replace``). Fields that hold no tensor (``None``, strings, counts) are left alone;
a tensor field without an action is refused, naming the field and the fix. ``g`` is exact iff it
is exact on every field; :meth:`~Structured.mask` masks every field. A check measures the output
field by field, each against its own scale (``CheckResult`` lists per-field errors).

>>> import torch
>>> from eqcheck.groups import SO3
>>> from eqcheck.actions.points import PointsRotation
>>> from eqcheck.actions.trivial import Trivial
>>> G = SO3()
>>> act = Structured(positions=PointsRotation(G), energy=Trivial(G))
>>> y = act(G.sample(1, generator=0)[0], {"positions": torch.randn(5, 3), "energy": torch.ones(1)})
>>> sorted(y), y["energy"].item()
(['energy', 'positions'], 1.0)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch

from eqcheck.actions.base import Action
from eqcheck.errors import InvalidArgument, ShapeMismatch, check_type
from eqcheck.groups import Element
from eqcheck.util.trees import fields_of, rebuild

__all__ = ["Structured"]


def _holds_tensor(v: Any) -> bool:
    if isinstance(v, torch.Tensor) or isinstance(getattr(v, "tensor", None), torch.Tensor):
        return True
    if isinstance(v, (tuple, list)):
        return any(_holds_tensor(u) for u in v)
    f = fields_of(v)
    return f is not None and any(_holds_tensor(u) for u in f.values())


class Structured(Action):
    """The field-by-field action of named actions of one group on structured data.

    **Arguments:**

    - ``fields``: a mapping ``{field name: Action}`` (positional), and/or the same as keyword
      arguments: ``Structured(positions=PointsRotation(G), energy=Trivial(G))``.

    Every action must act through one group (or a group that embeds into the first one's, as for
    :class:`~eqcheck.actions.pair.Pair`).
    """

    def __init__(self, fields: Mapping[str, Action] | None = None, /, **more: Action):
        acts: dict[str, Action] = {}
        if fields is not None:
            if not isinstance(fields, Mapping):
                raise InvalidArgument(
                    f"Structured: expected a mapping of field names to actions, got {type(fields).__name__}; "
                    "write Structured(positions=..., energy=...) or Structured({'positions': ...})"
                )
            acts.update({str(k): v for k, v in fields.items()})
        for k, v in more.items():
            if k in acts:
                raise InvalidArgument(f"Structured: field {k!r} is given twice (in the mapping and as a keyword)")
            acts[k] = v
        if not acts:
            raise InvalidArgument("Structured: expected at least one field, got none; e.g. Structured(x=Trivial(G))")
        from eqcheck.actions.reps import text_action  # a representation's text stands for its RepAction

        acts = {k: text_action(act, f"Structured field {k!r}") for k, act in acts.items()}
        for k, act in acts.items():
            check_type(act, Action, f"Structured field {k!r}")
        first = next(iter(acts.values()))
        group = first.group
        for k, act in acts.items():
            if act.group != group and not act.group.embeds_into(group):
                raise InvalidArgument(
                    f"Structured: all fields must act through one group, got {first.name} of {group.name} "
                    f"and field {k!r}: {act.name} of {act.group.name}; build them with the same group"
                )
        super().__init__(group)
        self.fields = acts
        self.always_exact = all(act.always_exact for act in acts.values())
        self.name = "Structured(" + ", ".join(f"{k}={a.name}" for k, a in acts.items()) + ")"

    def is_exact(self, g: Element) -> bool:
        g = self.group.coerce(g)
        return all(act.is_exact(g) for act in self.fields.values())

    def validate(self, x: Any) -> None:
        have = fields_of(x)
        if have is None:
            raise InvalidArgument(
                f"{self.name}: expected a dict, named tuple or dataclass with fields "
                f"{sorted(self.fields)}, got {type(x).__name__}"
            )
        missing = [k for k in self.fields if k not in have]
        if missing:
            raise ShapeMismatch(
                f"{self.name}: the data has no field(s) {missing} (it has {sorted(have)}); "
                "rename the actions to the data's fields"
            )
        unknown = [k for k, v in have.items() if k not in self.fields and _holds_tensor(v)]
        if unknown:
            raise InvalidArgument(
                f"{self.name}: field(s) {unknown} hold tensors but have no action; add e.g. "
                f"{unknown[0]}=Trivial(group) if the group leaves them unchanged"
            )
        for k, act in self.fields.items():
            try:
                act.validate(have[k])
            except (InvalidArgument, ShapeMismatch) as e:
                raise type(e)(f"field {k!r}: {e}") from None

    def apply(self, g: Element, x: Any) -> Any:
        have = fields_of(x)
        return rebuild(x, {k: act(g, have[k]) for k, act in self.fields.items()})

    def mask(self, y: Any) -> Any:
        have = fields_of(y)
        if have is None:
            return y
        return rebuild(y, {k: act.mask(have[k]) for k, act in self.fields.items() if k in have})
