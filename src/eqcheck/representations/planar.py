"""Irreps of the planar reflection groups D_N and O(2).

With elements ``(theta, f)`` of matrix ``R(theta) F^f`` (``F = diag(-1, 1)``, see
:mod:`eqcheck.groups.dihedral`):

- 2D irreps of frequency ``k >= 1`` (``k < N/2`` for D_N): ``rho_k(theta, f) = R(k theta) F^f``
  (``rho_1`` is the defining representation); named ``"irrep(k)"``;
- 1D irreps ``"irrep(0+)"`` (trivial) and ``"irrep(0-)"`` (the determinant: ``-1`` on reflections);
- for even N also ``"irrep(N/2+)"`` and ``"irrep(N/2-)"``: ``(-1)^index`` times ``+-1`` on reflections.

These are escnn's irreps up to a change of basis (escnn reflects about the x axis in the
abstract group); escnn's own matrices are read directly by :mod:`eqcheck.interop.escnn`.

>>> from eqcheck.groups import D
>>> planar_irrep(D(4), 2, -1).name, planar_irrep(D(4), 0, -1)(D(4).element(index=0, flip=True)).item()
('irrep(2-)', -1.0)
"""

from __future__ import annotations

import math

import torch

from eqcheck.errors import InvalidArgument
from eqcheck.groups import DihedralGroup, Element, Group, O2Group
from eqcheck.groups.dihedral import planar_matrix
from eqcheck.representations.base import Representation

__all__ = ["planar_irrep"]


def _angle(g: Element) -> tuple[float, int]:
    if isinstance(g.group, DihedralGroup):
        return 2 * math.pi * g.key[0] / g.group.N, g.key[1]
    return g.key


def planar_irrep(group: Group, k: int, parity: int | None = None) -> Representation:
    """The irrep of frequency ``k`` of ``D(N)`` or ``O2()``; ``parity`` (+1 / -1, default +1)
    picks between the two 1D irreps of frequency 0 (and N/2); 2D irreps take no parity."""
    if not isinstance(group, (DihedralGroup, O2Group)):
        raise InvalidArgument(f"planar_irrep needs D(N) or O2(), got {group.name}")
    one_d = k == 0 or (isinstance(group, DihedralGroup) and 2 * k == group.N)
    if isinstance(group, DihedralGroup) and 2 * k > group.N:
        raise InvalidArgument(f"{group.name} has irreps of frequency 0..{group.N // 2}, got k={k}")
    if not one_d:
        if parity not in (None, 1):
            raise InvalidArgument(f"the 2D irrep of frequency {k} of {group.name} has no parity variant; drop parity=")

        def matrix(g: Element) -> torch.Tensor:
            theta, f = _angle(g)
            return planar_matrix(k * theta, f)

        return Representation(group, 2, matrix, f"irrep({k})")
    p = 1 if parity is None else parity
    if p not in (1, -1):
        raise InvalidArgument(f"parity must be +1 or -1, got {parity!r}")

    def matrix1(g: Element) -> torch.Tensor:
        theta, f = _angle(g)
        v = (p if f else 1) * (math.cos(k * theta) if k else 1.0)
        return torch.tensor([[round(v)]], dtype=torch.float64)

    return Representation(group, 1, matrix1, f"irrep({k}{'+' if p > 0 else '-'})")
