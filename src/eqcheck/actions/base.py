"""The :class:`Action` interface: how a group element acts on one kind of data.

An action of ``G`` on a set ``X`` is a map ``(g, x) -> g.x`` with

.. math::  e.x = x, \\qquad g.(h.x) = (gh).x .

On a pixel grid only some elements act exactly (multiples of 90 degrees permute pixels); the
others interpolate and satisfy these laws only approximately. :meth:`Action.is_exact` says which;
a check must not average exact and approximate elements together.

Actions are pure: ``action(g, x)`` never modifies ``x`` and returns the same dtype and device.

**Masks.** An action may restrict attention to a region, e.g. the inscribed disc of an image
(``ImageRotation(..., mask="circle")``). Then ``action(g, x)`` is masked, and a check compares
``action.mask(f(in_action(g, x)))`` with ``action(g, f(x))``: :meth:`Action.mask` is the projection
to apply to the other side (the identity for unmasked actions), so both sides are masked.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

from eqcheck.errors import EqcheckError, check_type
from eqcheck.groups import Element, Group

__all__ = ["Action"]


class Action(ABC):
    """An action of ``group`` on data; subclasses implement :meth:`apply`, :meth:`validate`
    and, when some elements are inexact, :meth:`is_exact` / :meth:`exact_elements`.

    ``always_exact`` is True when every element acts exactly (matrix products, permutations).
    """

    group: Group
    name: str
    always_exact: bool = True

    def __init__(self, group: Group):
        check_type(group, Group, "group")
        self.group = group

    def __call__(self, g: Element, x: Any) -> Any:
        """``g.x``: validates ``x``, carries ``g`` into :attr:`group` (canonical embedding) and applies."""
        g = self.group.coerce(g)
        self.validate(x)
        return self.apply(g, x)

    @abstractmethod
    def apply(self, g: Element, x: Any) -> Any:
        """``g.x`` for an element of :attr:`group` and validated ``x`` (no checks)."""

    @abstractmethod
    def validate(self, x: Any) -> None:
        """Raise :class:`~eqcheck.errors.EqcheckError` (naming expected and found) if ``x`` does not fit."""

    def is_exact(self, g: Element) -> bool:
        """True when ``g`` acts exactly on this kind of data (a permutation or a matrix product)."""
        self.group.coerce(g)
        return True

    def exact_elements(self) -> list[Element]:
        """The elements that act exactly, identity first.

        Finite group: every exact element. Continuous group with finitely many exact elements
        (image rotations of SO(2): the multiples of 90 degrees): those. A continuous group whose
        elements all act exactly raises :class:`EqcheckError` (sample the group instead).
        """
        if self.group.is_finite:
            return [g for g in self.group.elements() if self.is_exact(g)]
        if self.always_exact:
            raise EqcheckError(
                f"every element of {self.group.name} acts exactly under {self.name}; there is no finite "
                f"list: sample {self.group.name} (group.sample(n) or eqcheck.strategies.elements)"
            )
        return [g for g in self.group.special_elements() if self.is_exact(g)]

    def mask(self, y: Any) -> Any:
        """The projection applied to the other side of a comparison (identity unless masked)."""
        return y

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name}>"
