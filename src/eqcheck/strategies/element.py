"""Hypothesis strategies for group elements.

Group elements shrink toward the identity and try the special cases first (identity, multiples
of 90 degrees, near-identity rotations); D_N, O(2), O(3), S_n, E(n) and products are drawn by
:mod:`eqcheck.strategies.groups`.

>>> from hypothesis import given
>>> from eqcheck.groups import C
>>> @given(elements(C(8)))
... def test_inverse(g):
...     assert (g * g.inverse()).is_identity
>>> test_inverse()
"""

from __future__ import annotations

import math
from typing import Any

from hypothesis import strategies as st
from hypothesis.strategies import SearchStrategy

from eqcheck.actions.base import Action
from eqcheck.errors import InvalidArgument, check_type
from eqcheck.groups import CyclicGroup, Element, Group, SO2Group, SO3Group
from eqcheck.strategies.groups import group_elements

__all__ = ["elements", "generic_elements", "special_examples", "with_special_examples", "exact_elements", "SEEDS"]

NEAR_IDENTITY = 1e-3  # radians: the largest "near-identity" angle drawn
#: Seeds for the seeded strategies (samplers and tensor fills): shrink toward 0.
SEEDS = st.integers(min_value=0, max_value=2**31 - 1)


def elements(group: Group) -> SearchStrategy[Element]:
    """Elements of ``group``.

    - C_N: index ``0..N-1``, shrinking toward index 0 (the identity), then small rotations.
    - SO(2): first the special angles 0, 90, 180, 270 degrees, then near-identity angles
      (``|theta| <= 1e-3``, shrinking toward 0), then uniform angles in ``[0, 2*pi)``; shrinks
      toward the earlier branches, i.e. toward the identity. A derandomised profile of a few
      examples may draw only the special cases: property tests should draw
      :func:`generic_elements` and list the special ones with ``@example``.
    - SO(3): first the identity and the 90/180/270-degree rotations about x, y and z, then
      near-identity rotations (angle ``<= 1e-3`` about any axis), then Haar-random rotations (a
      uniform point of the unit 4-ball normalised to a unit quaternion); shrinks likewise.
    - D_N, O(2), O(3), S_n, E(n), direct products: :mod:`eqcheck.strategies.groups` (each shrinks
      toward the identity).
    - Other groups: ``sampled_from(elements())`` if finite (shrinks to the first), else a seeded
      ``group.sample``.
    """
    check_type(group, Group, "group")
    if isinstance(group, CyclicGroup):
        return st.integers(0, group.N - 1).map(lambda k: group.element(index=k))
    if isinstance(group, SO2Group):
        return st.one_of(
            st.sampled_from(group.special_elements()),
            st.floats(-NEAR_IDENTITY, NEAR_IDENTITY, allow_nan=False).map(lambda t: group.element(radians=t)),
            st.floats(0.0, 2 * math.pi, exclude_max=True, allow_nan=False).map(lambda t: group.element(radians=t)),
        )
    if isinstance(group, SO3Group):
        unit = st.floats(-1.0, 1.0, allow_nan=False)
        axes = st.tuples(unit, unit, unit).filter(lambda a: sum(c * c for c in a) > 1e-4)
        near = st.tuples(st.floats(0.0, NEAR_IDENTITY, allow_nan=False), axes).map(
            lambda ta: group.element(radians=ta[0], axis=ta[1])
        )
        haar = (
            st.tuples(unit, unit, unit, unit)
            .filter(lambda q: 1e-2 <= sum(c * c for c in q) <= 1.0)
            .map(lambda q: group.element(quaternion=q))
        )
        return st.one_of(st.sampled_from(group.special_elements()), near, haar)
    more = group_elements(group, elements)  # D_N, O(2), O(3), S_n, E(n), products
    if more is not None:
        return more
    if group.is_finite:
        return st.sampled_from(group.elements())
    return SEEDS.map(lambda s: group.sample(1, generator=s)[0])


#: A generic element keeps at least this distance (radians) from the special ones (the identity,
#: the quarter turns): a defect that only shows away from them is then visible.
GENERIC_MARGIN = 0.05


def _generic(group: Group, g: Element) -> bool:
    if isinstance(group, SO2Group):
        r = g.radians % (math.pi / 2)
        return GENERIC_MARGIN < r < math.pi / 2 - GENERIC_MARGIN
    w = abs(g.quaternion[0])  # cos(angle / 2); angle near 0 or a quarter turn about an axis is special
    angle = 2 * math.acos(min(1.0, w))
    axis_aligned = max(abs(c) for c in g.quaternion[1:]) > (1 - 1e-3) * math.sqrt(max(1e-300, 1 - w * w))
    return angle > GENERIC_MARGIN and not axis_aligned


def generic_elements(group: Group) -> SearchStrategy[Element]:
    """Generic elements of SO(2) or SO(3) in every example: ``group.sample`` from a drawn seed
    (uniform angles; Haar-random rotations), at least :data:`GENERIC_MARGIN` from the identity and the
    quarter turns (and not about a coordinate axis, for SO(3)). Shrinks toward seed 0.

    Why not :func:`elements`: its ``one_of`` tries the special cases first, and a derandomised
    profile of a few examples (``EQCHECK_PROFILE=fast``: 8) can draw nothing else, so a defect that
    vanishes at the special elements (``D(x) + 0.001 y^3`` on a decoder) passes. Put the special
    elements in ``@example`` (:func:`special_examples`) and draw these.
    """
    check_type(group, Group, "group")
    if not isinstance(group, (SO2Group, SO3Group)):
        raise InvalidArgument(
            f"generic_elements draws from SO(2) or SO(3); for a finite group such as {group.name} use "
            f"elements(group), which can list every element"
        )
    return SEEDS.map(lambda s: group.sample(1, generator=s)[0]).filter(lambda g: _generic(group, g))


def special_examples(group: Group) -> list[Element]:
    """The special elements of ``group`` other than the identity, for ``@example`` decorators: the
    identity leaves every input unchanged, so a check at it alone is degenerate (no evidence;
    ``assert_equivariant`` raises on its ``untested``)."""
    check_type(group, Group, "group")
    specials = list(group.special_elements()) if hasattr(group, "special_elements") else []
    return [g for g in specials if not g.is_identity]


def with_special_examples(group: Group, name: str = "g", **fixed: Any):
    """A decorator: one ``@example(**{name: g}, **fixed)`` per special element of ``group``
    (:func:`special_examples`), stacked on a ``@given`` test that draws generic elements::

        @with_special_examples(SO3(), seed=0)
        @given(g=generic_elements(SO3()), seed=st.integers(0, 2**16))
        def test_commutes(g, seed): ...
    """
    from hypothesis import example

    specials = special_examples(group)

    def decorate(test: Any) -> Any:
        for g in specials:
            test = example(**{name: g}, **fixed)(test)
        return test

    return decorate


def exact_elements(action: Action) -> SearchStrategy[Element]:
    """Elements other than the identity that ``action`` applies exactly (``action.is_exact(g)``):
    ``sampled_from`` the non-identity ``action.exact_elements()`` (the identity is degenerate: a
    check at it alone is no evidence), or :func:`elements` of the group when every element acts
    exactly on a continuous group."""
    check_type(action, Action, "action")
    if not action.group.is_finite and action.always_exact:
        return elements(action.group)
    exact = [g for g in action.exact_elements() if not g.is_identity]
    if not exact:
        raise InvalidArgument(f"{action.name} has no exact element to draw")
    return st.sampled_from(exact)
