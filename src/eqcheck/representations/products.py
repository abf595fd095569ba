"""Representations of product and Euclidean groups built from those of their parts.

- :func:`outer`: for ``G = G_1 x ... x G_k`` and ``rho_i`` of ``G_i``, the outer tensor product
  ``rho(g_1, ..., g_k) = rho_1(g_1) (x) ... (x) rho_k(g_k)`` (Kronecker, first factor outermost).
  Node features ``(n, d)`` of a molecule under ``S_n x SO(3)`` are ``outer(vector(S(n)), rho)``
  on the flattened trailing axes (row-major: node index outer, feature inner); a factor with
  ``None`` contributes nothing (the trivial representation of dimension 1).
- :func:`pullback`: a representation of the rotations ``O(n)`` (or ``SO(n)``) seen as one of
  ``E(n)`` through ``(r, t) -> r``: vectors, forces and irreps ignore translations.

>>> from eqcheck.groups import SO3, S, DirectProduct
>>> from eqcheck.representations import vector
>>> rho = outer(vector(S(3)), vector(SO3()))
>>> rho.group.name, rho.dim, str(rho)
('S3 x SO(3)', 9, 'S3 x SO(3): [vector]x[vector]')
"""

from __future__ import annotations

import torch

from eqcheck.errors import InvalidArgument, check_type
from eqcheck.groups import DirectProduct, DirectProductGroup, Element, EuclideanGroup, Group
from eqcheck.representations.base import Representation, trivial

__all__ = ["outer", "pullback"]


def outer(*reps: Representation | None, group: DirectProductGroup | None = None) -> Representation:
    """The outer tensor product of one representation per factor (``None``: trivial) as a
    representation of ``group`` (default ``DirectProduct`` of the factors' groups)."""
    if group is None:
        if any(r is None for r in reps):
            raise InvalidArgument("outer(..., None, ...) needs group=DirectProduct(...) to know the trivial factor's group")
        group = DirectProduct(*(r.group for r in reps))
    check_type(group, DirectProductGroup, "group")
    if len(reps) != len(group.factors):
        raise InvalidArgument(f"outer: {group.name} has {len(group.factors)} factors, got {len(reps)} representations")
    full = []
    for i, (r, f) in enumerate(zip(reps, group.factors)):
        r = trivial(f) if r is None else r
        check_type(r, Representation, f"outer argument {i}")
        if r.group != f:
            raise InvalidArgument(f"outer: representation {i} ({r.name}) is of {r.group.name}, but factor {i} of "
                                  f"{group.name} is {f.name}")
        full.append(r)

    def matrix(g: Element) -> torch.Tensor:
        m = torch.ones(1, 1, dtype=torch.float64)
        for i, r in enumerate(full):
            m = torch.kron(m, r(group.factor(g, i)))
        return m

    dim = 1
    for r in full:
        dim *= r.dim
    name = "x".join(f"[{r.name}]" for r in full)
    return Representation(group, dim, matrix, name)


def pullback(rep: Representation, group: Group) -> Representation:
    """``rep`` of ``group.rotations`` as a representation of the Euclidean ``group``
    (``rho(r, t) = rep(r)``); the name is kept (``"1o"`` of E(3) is ``1o`` of its rotation)."""
    check_type(rep, Representation, "rep")
    if not isinstance(group, EuclideanGroup):
        raise InvalidArgument(f"pullback needs a Euclidean group E(n) / SE(n), got {group.name}")
    if not group.rotations.embeds_into(rep.group) and rep.group != group.rotations:
        raise InvalidArgument(f"pullback: {rep.name} is of {rep.group.name}, but the rotations of {group.name} "
                              f"are {group.rotations.name}")
    return Representation(group, rep.dim, lambda g: rep(group.rotation_part(g)), rep.name, None)
