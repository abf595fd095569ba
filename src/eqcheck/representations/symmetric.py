"""Representations of the symmetric group S_n: the sign and the permutation representation.

- ``sign(S(n))``: ``rho(p) = [[sgn p]]``, ``-1`` on odd permutations (an antisymmetric function of
  the nodes, e.g. a determinant);
- ``vector(S(n))`` (:func:`eqcheck.representations.vector`): the ``n x n`` permutation matrix
  ``P e_j = e_{p(j)}``, one value per node.

>>> from eqcheck.groups import S
>>> sign(S(3))(S(3).element(cycles=[(0, 1)])).item()
-1.0
"""

from __future__ import annotations

import torch

from eqcheck.errors import InvalidArgument
from eqcheck.groups import Element, Group, SymmetricGroup
from eqcheck.representations.base import Representation

__all__ = ["sign"]


def sign(group: Group) -> Representation:
    """The sign representation of ``S(n)`` (more generally ``g -> [[g.parity]]``, the determinant
    of a reflection group)."""
    if not isinstance(group, Group):
        raise InvalidArgument(f"sign(group) needs an eqcheck group, got {group!r}")
    if isinstance(group, SymmetricGroup) or group.name in ("O(2)", "O(3)") or group.name.startswith("D"):
        def matrix(g: Element) -> torch.Tensor:
            return torch.tensor([[float(g.parity)]], dtype=torch.float64)

        return Representation(group, 1, matrix, "sign")
    raise InvalidArgument(f"sign(group) needs S(n) or a group with reflections (D(N), O(2), O(3)), got {group.name}")
