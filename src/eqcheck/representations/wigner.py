"""Real Wigner-D matrices: the irreducible representations ``D_l`` of SO(3), any degree ``l``.

``D_l(R)`` is defined by the real spherical harmonics ``Y_l`` (orthonormal on the sphere):

.. math::  Y_l(R x) = D_l(R)\\, Y_l(x) \\quad \\text{for every } x, \\qquad D_l(R_1 R_2) = D_l(R_1) D_l(R_2).

**Basis.** Two orderings of the ``2l+1`` components are offered, both ``m = -l, ..., l``:

- ``polar="y"`` (the default, e3nn's convention): harmonics with **y** as the polar axis. For
  ``l = 1`` the basis is ``(x, y, z)``, so ``D_1(R) = R`` and an e3nn ``1o`` feature is an
  ordinary vector; ``l = 2`` is ``(xz, xy, y^2 - (x^2+z^2)/2, yz, (z^2-x^2)/2)`` up to constants,
  e3nn's order. Measured against e3nn 0.6.0's ``Irrep.D_from_matrix``: equal to float64 rounding.
- ``polar="z"``: the textbook real harmonics (z polar, Condon-Shortley phase cancelled, as on
  Wikipedia's "real form"), whose ``l = 1`` order is ``(y, z, x)``: ``D_1(R) = P R P^T`` with ``P``
  the cyclic permutation. Data written in that order (older e3nn releases' documentation speaks
  of "(y, z, x)") needs this basis.

The matrix is computed independently of e3nn/escnn: the harmonics are evaluated at ``4l + 4``
fixed points ``x_k`` of a Fibonacci sphere and ``D_l(R) = Y(R X) Y(X)^+`` (least squares, exact for
a representation; the pseudo-inverse is cached per ``l``), to about ``1e-14`` for ``l <= 8``.

>>> import torch
>>> R = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
>>> bool(torch.allclose(wigner_d(1, R), R, atol=1e-12))
True
>>> wigner_d(2, R).shape
torch.Size([5, 5])
"""

from __future__ import annotations

import functools
import math

import numpy as np
import torch

from eqcheck.errors import InvalidArgument, check_int, check_one_of

__all__ = ["associated_legendre", "wigner_d", "real_spherical_harmonics", "POLAR_AXES"]

POLAR_AXES = ("y", "z")
#: the largest degree offered: factorials of 2l stay exact in float64 well beyond this.
MAX_L = 20


def _check_l(l: int) -> int:
    l = check_int(l, "l")
    if not 0 <= l <= MAX_L:
        raise InvalidArgument(f"the degree l of an SO(3) irrep must be in 0..{MAX_L}, got l={l}")
    return l


def associated_legendre(l: int, m: int, x: np.ndarray) -> np.ndarray:
    """``P_l^m(x)`` for ``0 <= m <= l``, without the Condon-Shortley phase, by the standard
    three-term recurrence (numpy only: eqcheck's core has no scipy):
    ``P_m^m = (2m-1)!! (1-x^2)^{m/2}``, ``P_{m+1}^m = (2m+1) x P_m^m``,
    ``(l-m) P_l^m = (2l-1) x P_{l-1}^m - (l+m-1) P_{l-2}^m``."""
    x = np.asarray(x, dtype=np.float64)
    pmm = np.ones_like(x)
    if m > 0:
        s = np.sqrt(np.clip(1.0 - x * x, 0.0, None))
        double_factorial = 1.0
        for k in range(1, 2 * m, 2):
            double_factorial *= k
        pmm = double_factorial * s ** m
    if l == m:
        return pmm
    prev, cur = pmm, (2 * m + 1) * x * pmm
    for ll in range(m + 2, l + 1):
        prev, cur = cur, ((2 * ll - 1) * x * cur - (ll + m - 1) * prev) / (ll - m)
    return cur


def real_spherical_harmonics(l: int, points: np.ndarray, polar: str = "y") -> np.ndarray:
    """The ``2l+1`` real orthonormal spherical harmonics of degree ``l`` at unit ``points (K, 3)``:
    an array ``(K, 2l+1)``, ``m = -l..l`` (see the module docstring for the two bases)."""
    l = _check_l(l)
    polar = check_one_of(polar, POLAR_AXES, "polar")
    p = np.asarray(points, dtype=np.float64)
    # textbook harmonics of (x', y', z'); e3nn's y-polar ones are those of (z, x, y)
    x, y, z = (p[:, 2], p[:, 0], p[:, 1]) if polar == "y" else (p[:, 0], p[:, 1], p[:, 2])
    r = np.sqrt(x * x + y * y + z * z)
    cos_t = np.clip(z / r, -1.0, 1.0)
    phi = np.arctan2(y, x)
    out = np.empty((p.shape[0], 2 * l + 1))
    for m in range(0, l + 1):
        norm = math.sqrt((2 * l + 1) / (4 * math.pi) * math.factorial(l - m) / math.factorial(l + m))
        legendre = associated_legendre(l, m, cos_t)
        if m == 0:
            out[:, l] = norm * legendre
        else:
            out[:, l + m] = math.sqrt(2) * norm * legendre * np.cos(m * phi)
            out[:, l - m] = math.sqrt(2) * norm * legendre * np.sin(m * phi)
    return out


@functools.lru_cache(maxsize=None)
def _fit(l: int, polar: str) -> tuple[np.ndarray, np.ndarray]:
    """Fixed sample points (K, 3) and the pseudo-inverse of their harmonics (K, 2l+1)."""
    K = 4 * l + 4
    i = np.arange(K) + 0.5
    z = 1 - 2 * i / K
    t = math.pi * (1 + 5 ** 0.5) * i
    pts = np.stack((np.sqrt(1 - z * z) * np.cos(t), np.sqrt(1 - z * z) * np.sin(t), z), axis=1)
    return pts, np.linalg.pinv(real_spherical_harmonics(l, pts, polar).T)


def wigner_d(l: int, rotation: torch.Tensor, polar: str = "y") -> torch.Tensor:
    """``D_l(R)``: float64 ``(2l+1, 2l+1)`` for a 3x3 rotation matrix ``R`` (see the module docstring)."""
    l = _check_l(l)
    R = torch.as_tensor(rotation, dtype=torch.float64).detach().cpu()
    if R.shape != (3, 3):
        raise InvalidArgument(f"wigner_d expects a 3x3 rotation matrix, got shape {tuple(R.shape)}")
    if l == 0:
        return torch.ones(1, 1, dtype=torch.float64)
    if l == 1:  # exact: the harmonics of degree 1 are the coordinates, (x, y, z) or (y, z, x)
        return R.clone() if polar == "y" else R[[1, 2, 0]][:, [1, 2, 0]].clone()
    pts, pinv = _fit(l, check_one_of(polar, POLAR_AXES, "polar"))
    moved = pts @ R.numpy().T  # rows: R x_k
    return torch.from_numpy(real_spherical_harmonics(l, moved, polar).T @ pinv)
