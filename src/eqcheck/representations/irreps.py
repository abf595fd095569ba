"""The irreducible representations, one constructor for every group: :func:`irrep`.

``irrep(G, k)`` is the real irrep of frequency ``k`` (C_N, SO(2): ``R(k theta)``; D_N, O(2): with
the reflection, :mod:`eqcheck.representations.planar`) or of degree ``l = k`` (SO(3): the real
Wigner-D of :mod:`eqcheck.representations.wigner`; O(3): with parity,
:mod:`eqcheck.representations.o3`); E(n): the rotations' irrep pulled back (translations act
trivially). It sits above the per-group modules, which build on :mod:`.base`.

>>> from eqcheck.groups import C
>>> irrep(C(8), 1).dim
2
"""

from __future__ import annotations

import math

import torch

from eqcheck.errors import InvalidArgument, check_int, check_type
from eqcheck.groups import (
    CyclicGroup,
    DihedralGroup,
    Element,
    EuclideanGroup,
    Group,
    O2Group,
    O3Group,
    SO2Group,
    SO3Group,
)
from eqcheck.representations.base import Representation, renamed, trivial, vector
from eqcheck.representations.o3 import o3_irrep, so3_irrep
from eqcheck.representations.planar import planar_irrep
from eqcheck.representations.products import pullback

__all__ = ["irrep"]


def irrep(group: Group, k: int, parity: int | None = None, polar: str = "y") -> Representation:
    """The irreducible representation of frequency ``k`` (C_N, SO(2), D_N, O(2)) or degree
    ``l = k`` (SO(3), O(3)).

    C_N: ``0 <= k <= N // 2``; SO(2): ``k >= 0``; SO(3): any ``l`` (the real Wigner-D of
    :mod:`eqcheck.representations.wigner`, e3nn's basis; ``polar="z"``: the textbook basis); O(3): ``(l, parity)``
    (:mod:`eqcheck.representations.o3`, named ``"1o"``, ``"2e"``); D_N / O(2): :mod:`eqcheck.representations.planar`
    (``parity`` picks the 1D irreps); E(n): the rotations' irrep, ignoring translations.
    """
    check_type(group, Group, "group")
    k = check_int(k, "k")
    if k < 0:
        raise InvalidArgument(
            f"irrep frequency must be >= 0, got k={k} (R(-k theta) is R(k theta) conjugated by a flip)"
        )
    if isinstance(group, SO3Group):
        if k == 0 and polar == "y":
            return renamed(trivial(group), "irrep(0)")
        if k == 1 and polar == "y":
            return renamed(vector(group), "irrep(1)")
        return so3_irrep(k, polar)
    if isinstance(group, O3Group):
        return o3_irrep(k, parity, polar)
    if isinstance(group, (DihedralGroup, O2Group)):
        return planar_irrep(group, k, parity)
    if isinstance(group, EuclideanGroup):
        return pullback(irrep(group.rotations, k, parity, polar), group)
    if isinstance(group, CyclicGroup):
        if k > group.N // 2:
            raise InvalidArgument(
                f"{group.name} has irreps of frequency 0..{group.N // 2}, got k={k}; frequency k is "
                f"equivalent to N - k = {group.N - k} for C_N"
            )
        if 2 * k == group.N:
            return Representation(
                group, 1, lambda g: torch.tensor([[math.cos(math.pi * g.index)]], dtype=torch.float64), f"irrep({k})"
            )
    elif not isinstance(group, SO2Group):
        raise InvalidArgument(
            f"irrep() knows C_N, SO(2), SO(3), D_N, O(2), O(3) and E(n), got {group.name}; for S_n use "
            f"trivial, sign (eqcheck.representations.symmetric) or vector (the permutation representation)")
    if k == 0:
        return renamed(trivial(group), "irrep(0)")

    def matrix(g: Element) -> torch.Tensor:
        t = k * g.radians
        c, s = math.cos(t), math.sin(t)
        return torch.tensor([[c, -s], [s, c]], dtype=torch.float64)

    return Representation(group, 2, matrix, f"irrep({k})")
