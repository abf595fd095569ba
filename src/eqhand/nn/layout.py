r"""How a feature vector of an emlp representation splits into tensor-power copies.

Every representation the EMLP layers see is a direct sum of copies of tensor powers of the
defining representation ``V`` of a group ``G`` whose ``V`` is orthogonal (SO(2), SO(3), ...):

.. math::

    \rho \;=\; \bigoplus_{r} m_r \, V^{\otimes r}, \qquad
    \dim \rho = \sum_r m_r\, d^r \quad (d = \dim V).

A :class:`TensorLayout` records the multiplicities ``m_r`` and emlp's permutation ``perm`` that
takes a flat feature vector ``x`` (shape ``(..., dim)``, in the order the user's emlp ``Rep`` was
written) to the *grouped* order ``x[..., perm]``: the ``m_0`` scalars, then the ``m_1`` vectors,
then the ``m_2`` rank-2 tensors, each copy's ``d^r`` components contiguous and row-major
(``V (x) V`` as ``kron``). The grouped order is emlp's own canonical order (``SumRep.perm``), so the
grouped layout converts back with :meth:`TensorLayout.to_emlp` without a permutation.

Inside the layers a feature tensor travels as ``{rank: (N, d**r, m_r)}`` (:meth:`to_groups`:
component axis before copy axis), so that each contraction over copies is one GEMM.

The group acts on one copy of ``V^{(x) r}`` by ``kron(g, ..., g)`` (r factors); :meth:`rho` builds
the dense float64 matrix of the whole representation in the source order, which is what emlp's
``rho_dense`` gives (to float32 precision when jax's x64 mode is off).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import torch
from emlp.reps import Scalar, V
from emlp.reps.product_sum_reps import SumRep

__all__ = ["MAX_RANK", "RepError", "TensorLayout", "as_layout"]

#: Largest tensor rank recognised in a representation (rank-r copies have d**r components).
MAX_RANK = 6


class RepError(ValueError):
    """A representation is not a sum of tensor powers of an orthogonal defining representation."""


def _tensor_power(group: Any, rank: int) -> Any:
    return Scalar(group) if rank == 0 else (V**rank)(group)


def _rank_of(rep_type: Any, group: Any) -> int:
    """The r with ``rep_type == V**r`` over ``group``; raises :class:`RepError` otherwise."""
    if rep_type == Scalar:
        return 0
    for rank in range(1, MAX_RANK + 1):
        if rep_type == _tensor_power(group, rank):
            return rank
    raise RepError(
        f"expected a sum of tensor powers V**r (r <= {MAX_RANK}) of the defining representation of "
        f"{group}, found the component {rep_type!r}. Write the representation from V and Scalar "
        f"only, e.g. 3*V + 2*Scalar + V**2."
    )


@dataclass(frozen=True, eq=False)
class TensorLayout:
    """The multiplicities ``m_r`` of ``V^{(x) r}`` in a representation, and its source order.

    **Arguments:**

    - ``group``: the emlp group (its defining representation must be orthogonal).
    - ``counts``: ``{rank: multiplicity}``; zero multiplicities are dropped.
    - ``perm``: int array with ``x_grouped = x_source[..., perm]``, or ``None`` when the source
      order already is the grouped order.
    """

    group: Any
    counts: Mapping[int, int]
    perm: np.ndarray | None = None
    _source_rep: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not getattr(self.group, "is_orthogonal", False):
            raise RepError(
                f"expected a group with an orthogonal defining representation (SO(n), O(n), ...), "
                f"found {self.group}; the EMLP layers identify V with its dual."
            )
        clean = {}
        for rank, mult in sorted(dict(self.counts).items()):
            if not (isinstance(rank, (int, np.integer)) and 0 <= rank <= MAX_RANK):
                raise RepError(f"expected tensor ranks in 0..{MAX_RANK}, found rank={rank!r}")
            if not (isinstance(mult, (int, np.integer)) and mult >= 0):
                raise RepError(f"expected a non-negative int multiplicity, found {mult!r} for rank {rank}")
            if mult:
                clean[int(rank)] = int(mult)
        object.__setattr__(self, "counts", clean)
        if self.perm is not None:
            perm = np.asarray(self.perm, dtype=np.int64)
            if perm.shape != (self.size,) or not np.array_equal(np.sort(perm), np.arange(self.size)):
                raise RepError(f"expected perm to be a permutation of range({self.size}), found shape {perm.shape}")
            object.__setattr__(self, "perm", None if np.array_equal(perm, np.arange(self.size)) else perm)

    # --- construction -----------------------------------------------------------------------
    @classmethod
    def from_rep(cls, rep: Any, group: Any = None) -> "TensorLayout":
        """Read an emlp ``Rep`` (concrete, or abstract together with ``group``)."""
        if group is not None:
            rep = rep(group)
        if not getattr(rep, "concrete", False):
            raise RepError(
                f"expected a concrete emlp representation (one bound to a group, e.g. (3*V)(SO(3))), "
                f"found {rep!r}; pass group=... or call the rep on the group first."
            )
        canon, perm = rep.canonicalize()
        items = canon.reps.items() if isinstance(canon, SumRep) else [(canon, 1)]
        group = group if group is not None else _group_of(canon)
        counts: dict[int, int] = {}
        for rep_type, mult in items:
            rank = _rank_of(rep_type, group)
            counts[rank] = counts.get(rank, 0) + int(mult)
        ranks = [_rank_of(t, group) for t, _ in items]
        if ranks != sorted(ranks) or len(set(ranks)) != len(ranks):
            raise RepError(f"emlp's canonical order of {rep!r} is not sorted by tensor rank: {ranks}")
        return cls(group, counts, np.asarray(perm), rep)

    @classmethod
    def of(cls, group: Any, **counts: int) -> "TensorLayout":
        """``TensorLayout.of(SO(3), scalars=2, vectors=3, matrices=1)`` (grouped order)."""
        names = {"scalars": 0, "vectors": 1, "matrices": 2}
        unknown = set(counts) - set(names)
        if unknown:
            raise TypeError(f"unknown multiplicity names {sorted(unknown)}; expected {sorted(names)}")
        return cls(group, {names[k]: v for k, v in counts.items()})

    # --- sizes ------------------------------------------------------------------------------
    @property
    def d(self) -> int:
        """Dimension of the defining representation V."""
        return int(self.group.d)

    def dim(self, rank: int) -> int:
        """Components of one copy of ``V^{(x) rank}``: ``d**rank``."""
        return self.d**rank

    @property
    def ranks(self) -> tuple[int, ...]:
        return tuple(self.counts)

    @property
    def size(self) -> int:
        return sum(m * self.dim(r) for r, m in self.counts.items())

    @property
    def offsets(self) -> dict[int, tuple[int, int]]:
        """``{rank: (start, stop)}`` of each rank's block in the grouped order."""
        out, start = {}, 0
        for r, m in self.counts.items():
            out[r] = (start, start + m * self.dim(r))
            start += m * self.dim(r)
        return out

    @property
    def n_nonscalar(self) -> int:
        """Copies of rank >= 1 (each gets one gate in :func:`gated`)."""
        return sum(m for r, m in self.counts.items() if r > 0)

    def gated(self) -> "TensorLayout":
        """This layout plus one scalar gate per non-scalar copy (EMLP's ``gated(rep)``), grouped."""
        counts = dict(self.counts)
        counts[0] = counts.get(0, 0) + self.n_nonscalar
        return TensorLayout(self.group, counts)

    def grouped(self) -> "TensorLayout":
        """The same multiplicities in the grouped order (no permutation)."""
        return TensorLayout(self.group, self.counts)

    # --- emlp interop -----------------------------------------------------------------------
    def to_emlp(self) -> Any:
        """The emlp ``Rep``: the user's original one when read from a rep, else the grouped sum."""
        if self._source_rep is not None:
            return self._source_rep
        reps = [m * _tensor_power(self.group, r) for r, m in self.counts.items()]
        if not reps:
            raise RepError("an empty representation has no emlp Rep")
        total = reps[0]
        for rep in reps[1:]:
            total = total + rep
        return total

    def __str__(self) -> str:
        names = {0: "", 1: "V"}
        parts = [f"{m}{names.get(r, f'V^{r}')}" if r else f"{m}" for r, m in self.counts.items()]
        return f"{' + '.join(parts) or '0'} of {self.group}"

    def __repr__(self) -> str:
        return f"TensorLayout({self}, permuted={self.perm is not None})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TensorLayout):
            return NotImplemented
        same_perm = (self.perm is None and other.perm is None) or (
            self.perm is not None and other.perm is not None and np.array_equal(self.perm, other.perm)
        )
        return self.group == other.group and self.counts == other.counts and same_perm

    __hash__ = None  # type: ignore[assignment]

    # --- tensors ----------------------------------------------------------------------------
    def split(self, x: torch.Tensor) -> dict[int, torch.Tensor]:
        """``(..., size)`` in source order -> ``{rank: (..., m_r, d**r)}`` (views when unpermuted)."""
        if x.shape[-1] != self.size:
            raise ValueError(
                f"expected a trailing feature axis of size {self.size} ({self}), found shape {tuple(x.shape)}"
            )
        if self.perm is not None:
            x = x[..., torch.as_tensor(self.perm, device=x.device)]
        lead = x.shape[:-1]
        return {
            r: x[..., a:b].reshape(*lead, self.counts[r], self.dim(r)) for r, (a, b) in self.offsets.items()
        }

    def merge(self, groups: Mapping[int, torch.Tensor]) -> torch.Tensor:
        """Inverse of :meth:`split`: ``{rank: (..., m_r, d**r)}`` -> ``(..., size)`` in source order."""
        if set(groups) != set(self.counts):
            raise ValueError(f"expected tensor ranks {sorted(self.counts)}, found {sorted(groups)}")
        flat = [groups[r].flatten(-2) for r in self.counts]
        x = flat[0] if len(flat) == 1 else torch.cat(flat, dim=-1)
        if self.perm is not None:
            x = x[..., torch.as_tensor(np.argsort(self.perm), device=x.device)]
        return x

    def to_groups(self, x: torch.Tensor) -> dict[int, torch.Tensor]:
        """``(..., size)`` -> the layers' working format ``{rank: (N, d**r, m_r)}``.

        ``N`` is the product of the leading axes; the component axis comes before the copy axis
        ("component-major") so that every layer's heavy contraction is one GEMM over all copies.
        """
        flat = x.reshape(-1, x.shape[-1])
        return {r: g.transpose(-1, -2) for r, g in self.split(flat).items()}

    def from_groups(self, groups: Mapping[int, torch.Tensor], lead: tuple[int, ...]) -> torch.Tensor:
        """Inverse of :meth:`to_groups`: ``{rank: (N, d**r, m_r)}`` -> ``(*lead, size)``."""
        return self.merge({r: g.transpose(-1, -2) for r, g in groups.items()}).reshape(*lead, self.size)

    def rho(self, g: Any) -> torch.Tensor:
        """Dense float64 ``(size, size)`` matrix of the group element ``g`` (a ``(d, d)`` matrix).

        Block-diagonal ``kron(g, ..., g)`` per copy in the grouped order, permuted to the source
        order; ``x' = x @ rho(g).T`` is the action on row features.
        """
        g64 = torch.as_tensor(np.asarray(g, dtype=np.float64))
        if g64.shape != (self.d, self.d):
            raise ValueError(f"expected a ({self.d}, {self.d}) group element matrix, found {tuple(g64.shape)}")
        blocks = []
        for r, m in self.counts.items():
            k = torch.ones(1, 1, dtype=torch.float64)
            for _ in range(r):
                k = torch.kron(k, g64)
            blocks.extend([k] * m)
        dense = torch.block_diag(*blocks)
        if self.perm is None:
            return dense
        perm = torch.as_tensor(self.perm)
        out = torch.zeros_like(dense)
        out[perm[:, None], perm[None, :]] = dense
        return out


def _group_of(rep: Any) -> Any:
    if isinstance(rep, SumRep):
        for rep_type in rep.reps:
            group = getattr(rep_type, "G", None)
            if group is not None:
                return group
    group = getattr(rep, "G", None)
    if group is None:
        raise RepError(f"could not read the group of {rep!r}; build it as (...)(group)")
    return group


def as_layout(rep: Any, group: Any = None) -> TensorLayout:
    """A :class:`TensorLayout` from a layout (returned as is) or an emlp ``Rep``."""
    if isinstance(rep, TensorLayout):
        if group is not None and rep.group != group:
            raise RepError(f"expected a layout over {group}, found one over {rep.group}")
        return rep
    return TensorLayout.from_rep(rep, group)
