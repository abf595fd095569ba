r"""EMLP's cheap bilinear layer: a weight matrix built equivariantly from the input itself.

EMLP (Finzi et al. 2021, ``emlp.reps.bilinear_weights``) forms ``y = scale * W(x) x`` where every
block ``W_{ba}(x): V^{(x) a} -> V^{(x) b}`` of the weight transforms like ``V^{(x)(a+b)}`` (the
groups here are orthogonal, so ``V* = V``) and is filled *linearly* from those copies of the input
that have that very type:

.. math::

    W_{ba}(x)[o, c] = \sum_{s=1}^{S} P^{ba}[o, c, s]\; \mathrm{mat}\big(x_{a+b}[\sigma_s]\big),
    \qquad S = \min(m_{a+b}, d^{a+b}),

with ``sigma`` a choice of ``S`` copies among the ``m_{a+b}`` input copies of rank ``a+b`` (here
the first ``S``; emlp draws them at random, which is the same in distribution since the copies are
exchangeable at initialisation), and ``mat`` the reshape ``d^{a+b} -> (d^b, d^a)``. Since ``mat(x_{a+b})`` transforms as
``rho_b(g) M rho_a(g)^T``, the product ``W(x) x`` is equivariant:

.. math::

    f(\rho_{in}(g) x) = \rho_{out}(g) f(x) .

Blocks whose type ``a+b`` is absent from the input (or is the scalar type, ``a = b = 0``) are zero,
exactly as in emlp, so the free parameter count equals emlp's ``bilinear_weights(out, in)[0]``.
Differences from emlp: ``sigma`` is the first ``S`` copies (emlp: ``S`` random draws with
replacement), so no index gather is needed, and ``P`` starts with variance
``1 / sum_a m_a S_ba d^a`` instead of 1 so that wide layers stay O(1) at initialisation; the
forward scale 0.1 is emlp's.

Shapes: ``(..., rep_in.size()) -> (..., rep_out.size())``. Computation per block, on component-major
features ``(N, d^r, m_r)``: one small batched matmul
``u[n, (p, s), c] = sum_q mat_s(x)[n, p, q] x_a[n, q, c]`` and one GEMM
``(N d^b, S m) x (S m, n_b)`` that reads every coefficient of ``P`` once (blocks into the same
output rank share one GEMM); no dense ``W(x)`` is formed.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import torch
from torch import nn

from ._checks import check_features
from .layout import RepError, TensorLayout, as_layout

__all__ = ["EquivariantBilinear"]


class EquivariantBilinear(nn.Module):
    """EMLP's bilinear layer ``x -> scale * W(x) x`` (see the module docstring).

    **Arguments:**

    - ``rep_in``: emlp ``Rep`` or layout of the input ``x``.
    - ``rep_out``: the output rep; defaults to ``rep_in`` (as in EMLP's blocks).
    - ``scale``: constant factor of the output (EMLP uses 0.1).
    - ``group``: the emlp group, when the reps are abstract.
    - ``generator``: optional ``torch.Generator`` for the initialisation.

    Parameters: one matrix per output rank, ``weights["to{b}"]`` of shape ``(sum_a S_ba m_a, n_b)``
    (rows: blocks ``a`` in increasing rank, each ``(s, c)``-ordered: ``P^{ba}[o, c, s]`` at
    ``[(s, c), o]``).
    """

    def __init__(
        self,
        rep_in: Any,
        rep_out: Any = None,
        *,
        scale: float = 0.1,
        group: Any = None,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        self.layout_in: TensorLayout = as_layout(rep_in, group)
        self.layout_out: TensorLayout = self.layout_in if rep_out is None else as_layout(rep_out, group)
        if self.layout_in.group != self.layout_out.group:
            raise RepError(f"expected one group, found {self.layout_in.group} and {self.layout_out.group}")
        if not (isinstance(scale, (int, float)) and math.isfinite(scale)):
            raise ValueError(f"expected a finite scale, found {scale!r}")
        self.scale = float(scale)
        self.in_rep = self.layout_in.to_emlp()
        self.out_rep = self.layout_out.to_emlp()
        self.weights = nn.ParameterDict()
        self._blocks: list[tuple[int, int, int]] = []  # (rank_in, rank_out, S), grouped by rank_out
        counts_in = self.layout_in.counts
        for r_out, n in self.layout_out.counts.items():
            rows = 0
            for r_in, m in counts_in.items():
                tau = r_in + r_out
                if tau == 0 or tau not in counts_in:
                    continue
                s = min(counts_in[tau], self.layout_in.dim(tau))
                self._blocks.append((r_in, r_out, s))
                rows += s * m
            if rows:
                self.weights[f"to{r_out}"] = nn.Parameter(torch.empty(rows, n))
        self.reset_parameters(generator=generator)

    def fan_in(self, rank_out: int) -> int:
        """``sum_a m_a S_ba d^a`` over the blocks into rank ``rank_out``."""
        lin = self.layout_in
        return sum(lin.counts[a] * s * lin.dim(a) for a, b, s in self._blocks if b == rank_out)

    @torch.no_grad()
    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """Normal init with variance ``1 / fan_in``, so ``W(x) x`` is O(1) before the 0.1 scale."""
        for r_out in self.layout_out.counts:
            if f"to{r_out}" in self.weights:
                self.weights[f"to{r_out}"].normal_(0.0, 1.0 / math.sqrt(self.fan_in(r_out)), generator=generator)

    @property
    def free_dim(self) -> int:
        """Number of bilinear coefficients (emlp's ``bilinear_weights`` dimension)."""
        return sum(self.layout_out.counts[b] * self.layout_in.counts[a] * s for a, b, s in self._blocks)

    def forward_groups(self, groups: Mapping[int, torch.Tensor]) -> dict[int, torch.Tensor]:
        """``{rank: (N, d**r, m)}`` -> ``{rank: (N, d**r, n)}`` (component-major groups)."""
        ref = next(iter(groups.values()))
        n_batch = ref.shape[0]
        d = self.layout_in.d
        columns: dict[int, list[torch.Tensor]] = {}
        for r_in, r_out, s in self._blocks:
            d_in, d_out = d**r_in, d**r_out
            # mat_s[n, p, q] = x_{a+b}[n, (p, q), s] for the first S copies, laid out as (N, (p, s), q)
            mats = groups[r_in + r_out][..., :s].reshape(n_batch, d_out, d_in, s)
            mats = mats.transpose(2, 3).reshape(n_batch, d_out * s, d_in)
            x = groups[r_in]  # (N, d_in, m)
            u = mats * x if d_in == 1 and d_out * s <= 27 else torch.bmm(mats, x)  # (N, d_out*s, m)
            columns.setdefault(r_out, []).append(u.reshape(n_batch * d_out, -1))
        out = {}
        for r_out, n in self.layout_out.counts.items():
            if r_out in columns:  # one GEMM per output rank; scale the small result, not the GEMM
                us = columns[r_out]
                u = us[0] if len(us) == 1 else torch.cat(us, dim=1)
                out[r_out] = (self.scale * torch.mm(u, self.weights[f"to{r_out}"])).reshape(n_batch, d**r_out, n)
            else:
                out[r_out] = ref.new_zeros(n_batch, d**r_out, n)
        return out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(..., rep_in.size())`` -> ``(..., rep_out.size())``."""
        ref = next(iter(self.parameters()), None)
        check_features(x, self.layout_in.size, x if ref is None else ref, type(self).__name__)
        return self.layout_out.from_groups(self.forward_groups(self.layout_in.to_groups(x)), x.shape[:-1])

    def extra_repr(self) -> str:
        return f"{self.layout_in} -> {self.layout_out}, scale={self.scale}, free_dim={self.free_dim}"
