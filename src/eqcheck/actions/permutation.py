"""Permutations of nodes: node features, edge / adjacency tensors and edge lists (S_n).

A permutation ``p`` of ``S(n)`` moves node ``j`` to position ``p(j)`` (:mod:`eqcheck.groups.symmetric`):

.. math::  \\text{nodes: } (p.x)[p(j)] = x[j], \\qquad \\text{edges: } (p.A)[p(i), p(j)] = A[i, j],
           \\qquad \\text{edge lists: } p.(i, j) = (p(i), p(j)),

on the node axis (default ``-2``: ``(..., n, features)``), on both node axes of an edge tensor
(default ``(-3, -2)``: ``(..., n, n, features)``; ``(-2, -1)`` for a plain adjacency matrix), or on
the entries of a PyG-style ``edge_index`` ``(2, E)`` of node indices (the edge order is kept, so
edge features ``(E, d)`` are unchanged: :class:`Trivial`). Every element acts exactly.

>>> import torch
>>> from eqcheck.groups import S
>>> p = S(3).element(perm=(2, 0, 1))
>>> NodePermutation(S(3), axis=0)(p, torch.tensor([10.0, 20.0, 30.0])).tolist()
[20.0, 30.0, 10.0]
>>> EdgeIndexPermutation(S(3))(p, torch.tensor([[0, 1], [1, 2]])).tolist()
[[2, 0], [0, 1]]
"""

from __future__ import annotations

from typing import Any

import torch

from eqcheck.actions.base import Action
from eqcheck.errors import InvalidArgument, ShapeMismatch, check_int
from eqcheck.groups import Element, Group, SymmetricGroup

__all__ = ["NodePermutation", "EdgePermutation", "EdgeIndexPermutation"]


def _check_group(group: Group, who: str) -> SymmetricGroup:
    if not isinstance(group, SymmetricGroup):
        raise InvalidArgument(f"{who} needs a symmetric group S(n) (eqcheck.groups.S), got {group.name}")
    return group


def _inverse_index(g: Element, device: Any) -> torch.Tensor:
    """``p^{-1}`` as an index tensor: ``(p.x)[i] = x[p^{-1}(i)]``."""
    return torch.tensor(g.inverse().key, dtype=torch.long, device=device)


class NodePermutation(Action):
    """S_n permuting the node axis ``axis`` (default ``-2``) of a tensor."""

    always_exact = True

    def __init__(self, group: Group, axis: int = -2):
        super().__init__(_check_group(group, "NodePermutation"))
        self.axis = check_int(axis, "axis")
        self.name = f"NodePermutation({group.name}, axis {axis})"

    def validate(self, x: Any) -> None:
        if not isinstance(x, torch.Tensor):
            raise InvalidArgument(f"{self.name}: expected a tensor with {self.group.n} nodes on axis {self.axis}, "
                                  f"got {type(x).__name__}")
        if not -x.dim() <= self.axis < x.dim() or x.shape[self.axis] != self.group.n:
            found = x.shape[self.axis] if -x.dim() <= self.axis < x.dim() else "no such axis"
            raise ShapeMismatch(
                f"{self.name}: expected {self.group.n} nodes on axis {self.axis}, got {found} (shape {tuple(x.shape)}); "
                f"pass axis=... to NodePermutation for another layout")

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        return x.index_select(self.axis % x.dim(), _inverse_index(g, x.device))


class EdgePermutation(Action):
    """S_n permuting both node axes ``axes`` (default ``(-3, -2)``) of an edge / adjacency tensor."""

    always_exact = True

    def __init__(self, group: Group, axes: tuple[int, int] = (-3, -2)):
        super().__init__(_check_group(group, "EdgePermutation"))
        try:
            a, b = (check_int(v, "axes entry") for v in axes)
        except (TypeError, ValueError) as exc:
            raise InvalidArgument(f"axes must be two ints, got {axes!r}") from exc
        self.axes = (a, b)
        self.name = f"EdgePermutation({group.name}, axes {self.axes})"

    def validate(self, x: Any) -> None:
        if not isinstance(x, torch.Tensor):
            raise InvalidArgument(f"{self.name}: expected an edge tensor, got {type(x).__name__}")
        n = self.group.n
        for ax in self.axes:
            if not -x.dim() <= ax < x.dim() or x.shape[ax] != n:
                raise ShapeMismatch(
                    f"{self.name}: expected {n} nodes on axes {self.axes} (an (..., n, n, d) edge tensor; "
                    f"axes=(-2, -1) for an (n, n) adjacency), got shape {tuple(x.shape)}")
        if len({a % x.dim() for a in self.axes}) != 2:
            raise InvalidArgument(f"{self.name}: the two axes must differ, got {self.axes} for shape {tuple(x.shape)}")

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        inv = _inverse_index(g, x.device)
        for ax in self.axes:
            x = x.index_select(ax % x.dim(), inv)
        return x


class EdgeIndexPermutation(Action):
    """S_n relabelling the node indices of an integer ``edge_index`` (any shape, PyG's ``(2, E)``)."""

    always_exact = True

    def __init__(self, group: Group):
        super().__init__(_check_group(group, "EdgeIndexPermutation"))
        self.name = f"EdgeIndexPermutation({group.name})"

    def validate(self, x: Any) -> None:
        if not isinstance(x, torch.Tensor) or x.is_floating_point() or x.is_complex():
            raise InvalidArgument(f"{self.name}: expected an integer tensor of node indices (PyG edge_index (2, E)), "
                                  f"got {type(x).__name__ if not isinstance(x, torch.Tensor) else x.dtype}")
        if x.numel() and (int(x.min()) < 0 or int(x.max()) >= self.group.n):
            raise ShapeMismatch(f"{self.name}: node indices must be in 0..{self.group.n - 1}, got "
                                f"{int(x.min())}..{int(x.max())}")

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        return torch.tensor(g.key, dtype=x.dtype, device=x.device)[x]
