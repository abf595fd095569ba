"""Hypothesis strategies for the reflection, permutation, Euclidean and product groups.

Each shrinks toward the identity, like :func:`eqcheck.strategies.elements` for C_N / SO(2) /
SO(3) (which dispatches here):

- ``D(N)``: index and flip drawn independently (shrinks to index 0, no flip);
- ``O2()``: the special elements first, then near-identity rotations, then a uniform angle with
  a fair flip;
- ``O3()``: an SO(3) element (special, near-identity or Haar) times a parity (shrinks to +1);
- ``S(n)``: ``hypothesis.strategies.permutations`` (uniform; shrinks toward the identity);
- ``E(n, box)``: a rotation-group element and a translation uniform in ``[-box, box]^n``
  (shrinks toward 0);
- ``DirectProduct(...)``: one draw per factor.

>>> from hypothesis import given
>>> from eqcheck.groups import S
>>> from eqcheck.strategies import elements
>>> @given(group_elements(S(6), elements))
... def test_sign(g):
...     assert (g * g).parity == 1
>>> test_sign()
"""

from __future__ import annotations

import math
from collections.abc import Callable

from hypothesis import strategies as st
from hypothesis.strategies import SearchStrategy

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


def group_elements(group: Group, elements: Callable[[Group], SearchStrategy[Element]]
                   ) -> SearchStrategy[Element] | None:
    """The strategy for ``group``, or ``None`` when ``group`` is not one of those above.

    ``elements`` draws the elements of a factor or of the rotation part (O(3), E(n), products):
    :func:`eqcheck.strategies.elements` passes itself, so that this module sits below it.
    """
    if isinstance(group, DihedralGroup):
        return st.tuples(st.integers(0, group.N - 1), st.booleans()).map(
            lambda kf: group.element(index=kf[0], flip=kf[1]))
    if isinstance(group, O2Group):
        angle = st.floats(0.0, 2 * math.pi, exclude_max=True, allow_nan=False)
        near = st.floats(-NEAR_IDENTITY, NEAR_IDENTITY, allow_nan=False)
        return st.one_of(
            st.sampled_from(group.special_elements()),
            near.map(lambda t: group.element(radians=t)),
            st.tuples(angle, st.booleans()).map(lambda tf: group.element(radians=tf[0], flip=tf[1])),
        )
    if isinstance(group, O3Group):
        return st.tuples(elements(group.rotations), st.sampled_from([1, -1])).map(
            lambda rs: Element(group, (rs[0].key, rs[1])))
    if isinstance(group, SymmetricGroup):
        return st.permutations(list(range(group.n))).map(lambda p: group.element(perm=p))
    if isinstance(group, EuclideanGroup):
        t = st.floats(-group.box, group.box, allow_nan=False)
        return st.tuples(elements(group.rotations), st.tuples(*([t] * group.n))).map(
            lambda rt: group.element(rotation=rt[0], translation=rt[1]))
    if isinstance(group, DirectProductGroup):
        return st.tuples(*(elements(f) for f in group.factors)).map(lambda fs: group.element(factors=fs))
    return None
