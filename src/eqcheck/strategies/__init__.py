"""Hypothesis strategies: group elements (never the identity unless asked) and generic data they act on.

- :mod:`eqcheck.strategies.element`: ``elements(group)``, ``generic_elements``, ``exact_elements``,
  ``special_examples`` / ``with_special_examples``;
- :mod:`eqcheck.strategies.groups`: the reflection, permutation, Euclidean and product groups;
- :mod:`eqcheck.strategies.tensors`: ``images``, ``point_clouds``, ``field_tensors``.

>>> from hypothesis import given
>>> from eqcheck.groups import C
>>> @given(elements(C(8)))
... def test_inverse(g):
...     assert (g * g.inverse()).is_identity and not g.is_identity
>>> test_inverse()
"""

from eqcheck.strategies.element import (
    elements,
    exact_elements,
    generic_elements,
    is_degenerate_element,
    special_examples,
    with_special_examples,
)
from eqcheck.strategies.groups import group_elements
from eqcheck.strategies.tensors import DEFAULT_SIZES, cloud_degeneracy, field_tensors, image_asymmetry, images, point_clouds

__all__ = ["elements", "generic_elements", "special_examples", "with_special_examples", "exact_elements",
           "is_degenerate_element", "group_elements", "images", "point_clouds", "field_tensors", "DEFAULT_SIZES",
           "image_asymmetry", "cloud_degeneracy"]
