"""Hypothesis strategies for the reflection, permutation, Euclidean and product groups.

Each draws the identity only when asked (``identity=True``; otherwise it is filtered out, and
so is any element that moves nothing: see :func:`eqcheck.strategies.element.is_degenerate_element`),
and shrinks toward the simplest element, like :func:`eqcheck.strategies.elements` for C_N /
SO(2) / SO(3) (which dispatches here):

- ``D(N)``: index and flip drawn independently (shrinks to index 0 with the flip, or index 1);
- ``O2()``: the special elements first, then near-identity rotations, then a uniform angle with
  a fair flip;
- ``O3()``: an SO(3) element (special, near-identity or Haar, the identity allowed) times a
  parity, the pair (identity, +1) excluded: shrinks to the inversion;
- ``S(n)``: ``hypothesis.strategies.permutations`` (uniform; the identity permutation excluded);
- ``E(n, box)``: a rotation-group element and a translation in ``[-box, box]^n`` whose
  coordinates are 0 or at least ``1e-4 box`` in size (shrinks toward 0), the identity excluded;
- ``DirectProduct(...)``: one draw per factor (the identity allowed in each), not all identities.

>>> from hypothesis import given
>>> from eqcheck.groups import S
>>> from eqcheck.strategies import elements
>>> @given(group_elements(S(6), elements))
... def test_sign(g):
...     assert (g * g).parity == 1 and not g.is_identity
>>> test_sign()
"""

from __future__ import annotations

import math
from collections.abc import Callable

from hypothesis import strategies as st
from hypothesis.strategies import SearchStrategy

from eqcheck.errors import InvalidArgument
from eqcheck.groups import (
    DihedralGroup,
    DirectProductGroup,
    Element,
    EuclideanGroup,
    Group,
    O2Group,
    O3Group,
    SymmetricGroup,
)

__all__ = ["group_elements"]

NEAR_IDENTITY = 1e-3


def group_elements(group: Group, elements: Callable[..., SearchStrategy[Element]], identity: bool = False
                   ) -> SearchStrategy[Element] | None:
    """The strategy for ``group``, or ``None`` when ``group`` is not one of those above.

    ``elements(G, identity=True)`` draws the elements of a factor or of the rotation part (O(3),
    E(n), products): :func:`eqcheck.strategies.elements` passes itself, so that this module sits
    below it. The identity of ``group`` is drawn only with ``identity=True``.
    """
    from eqcheck.strategies.element import MIN_ANGLE, is_degenerate_element

    def keep(g: Element) -> bool:
        return identity or not (is_degenerate_element(g) or _moves_nothing(g))

    if isinstance(group, DihedralGroup):
        out = st.tuples(st.integers(0, group.N - 1), st.booleans()).map(
            lambda kf: group.element(index=kf[0], flip=kf[1]))
    elif isinstance(group, O2Group):
        angle = st.floats(0.0, 2 * math.pi, exclude_max=True, allow_nan=False)
        near = st.tuples(st.floats(MIN_ANGLE, NEAR_IDENTITY, allow_nan=False), st.booleans()).map(
            lambda tb: -tb[0] if tb[1] else tb[0])
        out = st.one_of(
            st.sampled_from([g for g in group.special_elements() if keep(g)]),
            near.map(lambda t: group.element(radians=t)),
            st.tuples(angle, st.booleans()).map(lambda tf: group.element(radians=tf[0], flip=tf[1])),
        )
    elif isinstance(group, O3Group):
        parities = [1, -1] if identity else [-1, 1]  # shrinks to the identity, or to the inversion
        out = st.tuples(elements(group.rotations, identity=True), st.sampled_from(parities)).map(
            lambda rs: Element(group, (rs[0].key, rs[1])))
    elif isinstance(group, SymmetricGroup):
        if group.n < 2 and not identity:
            raise InvalidArgument(f"{group.name} has no element but the identity; pass identity=True to draw it")
        out = st.permutations(list(range(group.n))).map(lambda p: group.element(perm=p))
    elif isinstance(group, EuclideanGroup):
        small = 1e-4 * group.box  # a shift below this moves nothing at the box's scale
        t = st.one_of(st.just(0.0), st.tuples(st.floats(small, group.box, allow_nan=False), st.booleans()).map(
            lambda tb: -tb[0] if tb[1] else tb[0]))
        out = st.tuples(elements(group.rotations, identity=True), st.tuples(*([t] * group.n))).map(
            lambda rt: group.element(rotation=rt[0], translation=rt[1]))
    elif isinstance(group, DirectProductGroup):
        out = st.tuples(*(elements(f, identity=True) for f in group.factors)).map(lambda fs: group.element(factors=fs))
    else:
        return None
    return out if identity else out.filter(keep)


def _moves_nothing(g: Element) -> bool:
    """The identity of a composite group drawn from near-identity parts: every part degenerate."""
    from eqcheck.strategies.element import is_degenerate_element

    group = g.group
    if isinstance(group, EuclideanGroup):
        rotation = Element(group.rotations, g.key[0])
        return is_degenerate_element(rotation) and not any(g.key[1])
    if isinstance(group, O3Group):
        return g.key[1] == 1 and is_degenerate_element(Element(group.rotations, g.key[0]))
    if isinstance(group, DirectProductGroup):
        return all(is_degenerate_element(group.factor(g, i)) for i in range(len(group.factors)))
    return False
