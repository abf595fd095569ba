"""Irreps of SO(3) of any degree and of O(3) with parity, named as in e3nn (``"2e"``, ``"1o"``).

SO(3): ``irrep(l)(R) = D_l(R)``, the real Wigner-D matrix of :mod:`eqcheck.representations.wigner`.
O(3) = SO(3) x {1, inversion}: the irrep ``(l, p)`` with parity ``p = +1`` ("e", even) or
``-1`` ("o", odd) is

.. math::  \\rho_{l,p}(R, s) = D_l(R)\\; p^{(1-s)/2}, \\qquad \\rho_{l,p}(-I) = p\\, I,

so ``1o`` is the ordinary vector (``rho(s R) = s R``, the defining matrix), ``1e`` the
pseudo-vector of a cross product or an angular momentum (``rho(s R) = R``: unchanged by the
inversion), ``0o`` a pseudo-scalar (a triple product). The basis is e3nn's (y-polar harmonics,
``l = 1`` in the order ``(x, y, z)``); ``polar="z"`` gives the textbook one, ``l = 1`` as
``(y, z, x)``, named ``"1o(z)"``.

>>> from eqcheck.groups import O3
>>> o3_irrep(1, -1).name, o3_irrep(1, +1)(O3().inversion()).diagonal().tolist()
('1o', [1.0, 1.0, 1.0])
"""

from __future__ import annotations

import torch

from eqcheck.errors import InvalidArgument, check_one_of
from eqcheck.groups import O3, SO3, Element
from eqcheck.representations.base import Representation
from eqcheck.representations.wigner import wigner_d

__all__ = ["so3_irrep", "o3_irrep", "irrep_name"]


def irrep_name(l: int, parity: int | None, polar: str = "y") -> str:
    """``"1o"``, ``"2e"`` (O(3)), ``"irrep(2)"`` (SO(3)); ``"(z)"`` appended for the z-polar basis."""
    base = f"irrep({l})" if parity is None else f"{l}{'e' if parity > 0 else 'o'}"
    return base if polar == "y" else f"{base}(z)"


def so3_irrep(l: int, polar: str = "y") -> Representation:
    """``D_l`` of SO(3) (dimension ``2l+1``)."""
    polar = check_one_of(polar, ("y", "z"), "polar")
    wigner_d(l, torch.eye(3, dtype=torch.float64), polar)  # validates l

    def matrix(g: Element) -> torch.Tensor:
        return wigner_d(l, g.matrix, polar)

    return Representation(SO3(), 2 * l + 1, matrix, irrep_name(l, None, polar))


def o3_irrep(l: int, parity: int | None = None, polar: str = "y") -> Representation:
    """The O(3) irrep ``(l, parity)``; ``parity`` +1 / -1, default ``(-1)^l`` (that of the
    spherical harmonics ``Y_l``: ``0e``, ``1o``, ``2e``, ...)."""
    polar = check_one_of(polar, ("y", "z"), "polar")
    parity = (-1) ** l if parity is None else parity
    if parity not in (1, -1):
        raise InvalidArgument(f"the parity of an O(3) irrep must be +1 (e, even) or -1 (o, odd), got {parity!r}")
    wigner_d(l, torch.eye(3, dtype=torch.float64), polar)
    G = O3()

    def matrix(g: Element) -> torch.Tensor:
        s = g.parity
        d = wigner_d(l, s * g.matrix, polar)
        return d if s > 0 or parity > 0 else -d

    return Representation(G, 2 * l + 1, matrix, irrep_name(l, parity, polar))
