r"""EquivariantLinear: a G-equivariant affine map between sums of tensor powers, run in torch.

For ``rho_in = ⊕_a m_a V^{(x) a}`` and ``rho_out = ⊕_b n_b V^{(x) b}``, every equivariant weight is

.. math::

    W = \bigoplus_{a, b} \sum_{k} C^{ab}_k \otimes B^{ab}_k ,
    \qquad C^{ab}_k \in \mathbb{R}^{n_b \times m_a},\;
    B^{ab}_k \in \mathrm{Hom}_G(V^{(x) a}, V^{(x) b})

with the small bases ``B`` from :func:`eqhand.nn.basis.hom_basis` (solved once by emlp) and free
coefficients ``C``. The layer satisfies

.. math::

    f(\rho_{in}(g)\, x) = \rho_{out}(g)\, f(x) \quad \forall g \in G .

It never forms ``W``. Features travel component-major, ``x_a`` of shape ``(N, d^a, m_a)``
(:meth:`TensorLayout.to_groups`); on one block
``y_b[n, p, o] = sum_{k,q,c} B_k[p, q] x_a[n, q, c] C_k[o, c]`` is one small matmul with the
bases, ``t[n, (p, k), c]``, and one GEMM ``(N d^b, k m_a) x (k m_a, n_b)`` that reads every
coefficient once (``(C (x) B) vec(X) = vec(C X B^T)``); blocks into the same output rank
share one GEMM (their ``t`` concatenated). A step costs ``O(N n m k d^2)`` and runs on any torch device.

The bias lives in the invariant part of ``rho_out`` only (``sum_k c_k u_k`` with ``u_k`` the
invariant vectors of ``V^{(x) b}``: the scalars, and e.g. the identity matrix in ``V (x) V``).

Shapes: ``forward`` maps ``(..., rho_in.size())`` to ``(..., rho_out.size())`` in the order the emlp
reps were written.

Initialisation: ``C^{ab}`` is normal with variance ``gain**2 * d^b / F_b`` where
``F_b = sum_a m_a k_ab`` is the number of coefficients feeding one output copy; with orthonormal
bases this keeps the per-component second moment of the output at ``gain**2`` times the input's.

Example::

    >>> from emlp.reps import V, Scalar
    >>> from emlp.groups import SO
    >>> layer = EquivariantLinear((3 * V + 2 * Scalar)(SO(3)), (2 * V + Scalar)(SO(3)))
    >>> layer(torch.randn(5, 11)).shape
    torch.Size([5, 7])
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
import torch
from torch import nn

from ._checks import check_features
from ._constants import ConstantTable
from .basis import hom_basis, invariant_basis
from .layout import RepError, TensorLayout, as_layout

__all__ = ["EquivariantLinear"]


class EquivariantLinear(nn.Module):
    """G-equivariant linear (affine) layer ``rho_in -> rho_out``; see the module docstring.

    **Arguments:**

    - ``rep_in``, ``rep_out``: emlp ``Rep`` objects (concrete, or abstract with ``group=``) or
      :class:`~eqhand.nn.layout.TensorLayout` s over the same group.
    - ``bias``: add the equivariant bias (invariant part of ``rep_out``).
    - ``gain``: initialisation gain (output second moment / input second moment per component).
    - ``group``: the emlp group, when the reps are abstract.
    - ``generator``: optional ``torch.Generator`` for a reproducible initialisation.

    Attributes ``in_rep`` / ``out_rep`` hold the emlp reps (read by eqcheck). Parameters: one
    coefficient matrix per output rank, ``weights["to{b}"]`` of shape ``(sum_a k_ab m_a, n_b)``
    (rows: the blocks ``a`` in increasing rank, each ``(k, c)``-ordered, i.e. ``C^{ab}_k``
    transposed; :meth:`block_weight` gives one block), and ``biases["{b}"]`` of shape
    ``(k_b, n_b)``. The bases are constants, not in the state dict.
    """

    def __init__(
        self,
        rep_in: Any,
        rep_out: Any,
        *,
        bias: bool = True,
        gain: float = 1.0,
        group: Any = None,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        self.layout_in: TensorLayout = as_layout(rep_in, group)
        self.layout_out: TensorLayout = as_layout(rep_out, group)
        if self.layout_in.group != self.layout_out.group:
            raise RepError(
                f"expected rep_in and rep_out over the same group, found {self.layout_in.group} "
                f"and {self.layout_out.group}"
            )
        self.group = self.layout_in.group
        self.in_rep = self.layout_in.to_emlp()
        self.out_rep = self.layout_out.to_emlp()
        self._bases = ConstantTable()
        self.weights = nn.ParameterDict()
        self.biases = nn.ParameterDict()
        self._pairs: list[tuple[int, int, int]] = []  # (rank_in, rank_out, k), grouped by rank_out
        self._rows: dict[tuple[int, int], tuple[int, int]] = {}  # rows of the block in weights["to{b}"]
        self._scales: dict[tuple[int, int], float | None] = {}
        for r_out, n in self.layout_out.counts.items():
            rows = 0
            for r_in, m in self.layout_in.counts.items():
                basis = hom_basis(self.group, r_in, r_out)
                k = basis.shape[0]
                if k == 0:
                    continue
                self._set_basis(r_in, r_out, basis)
                self._rows[(r_in, r_out)] = (rows, rows + k * m)
                self._pairs.append((r_in, r_out, k))
                rows += k * m
            if rows:
                self.weights[f"to{r_out}"] = nn.Parameter(torch.empty(rows, n))
        if bias:
            for r_out, n in self.layout_out.counts.items():
                inv = invariant_basis(self.group, r_out)
                if inv.shape[0]:
                    self._bases.add(f"bias{r_out}", inv.T)  # (d_out, k_b)
                    self.biases[str(r_out)] = nn.Parameter(torch.zeros(inv.shape[0], n))
        if not self._pairs and not len(self.biases):
            raise RepError(
                f"the only equivariant linear map {self.layout_in} -> {self.layout_out} is zero "
                f"(emlp's basis is empty); add scalars or matching tensor types to one side"
            )
        self.reset_parameters(gain=gain, generator=generator)

    def _set_basis(self, rank_in: int, rank_out: int, basis: Any) -> None:
        """Install the basis ``(k, d_out, d_in)`` of one block (negative controls replace it)."""
        basis = np.asarray(basis, dtype=np.float64)
        self._bases.add(f"{rank_in}>{rank_out}", basis)
        # t[n, (p, k), c] = sum_q B[k, p, q] x[n, q, c]: the bases as a (d_out k, d_in) matrix, or a
        # plain scale when the only map is a multiple of the identity (V -> V for SO(3), scalars)
        self._bases.add(f"{rank_in}>{rank_out}:t", np.transpose(basis, (1, 0, 2)).reshape(-1, basis.shape[2]))
        self._scales[(rank_in, rank_out)] = _identity_scale(basis)

    # --- parameters -------------------------------------------------------------------------
    def fan_in(self, rank_out: int) -> int:
        """Free coefficients feeding one output copy of rank ``rank_out``: ``sum_a m_a k_ab``."""
        return sum(k * self.layout_in.counts[a] for a, b, k in self._pairs if b == rank_out)

    @torch.no_grad()
    def reset_parameters(self, gain: float = 1.0, generator: torch.Generator | None = None) -> None:
        """Variance-preserving normal init of the coefficients (see module docstring); zero bias."""
        if not (isinstance(gain, (int, float)) and math.isfinite(gain) and gain > 0):
            raise ValueError(f"expected a positive finite gain, found {gain!r}")
        for r_out in self.layout_out.counts:
            if f"to{r_out}" in self.weights:
                std = gain * math.sqrt(self.layout_out.dim(r_out) / self.fan_in(r_out))
                self.weights[f"to{r_out}"].normal_(0.0, std, generator=generator)
        for p in self.biases.values():
            p.zero_()

    def block_weight(self, rank_in: int, rank_out: int) -> torch.Tensor:
        """The coefficients of one block as a ``(k, m_a, n_b)`` view (``C^{ab}_k[o, c]`` at ``[k, c, o]``)."""
        a0, a1 = self._rows[(rank_in, rank_out)]
        k = next(k for a, b, k in self._pairs if (a, b) == (rank_in, rank_out))
        return self.weights[f"to{rank_out}"][a0:a1].view(k, self.layout_in.counts[rank_in], -1)

    @property
    def free_dim(self) -> int:
        """Dimension of the space of equivariant weights and biases (what the constraint leaves)."""
        weights = sum(self.layout_out.counts[b] * self.layout_in.counts[a] * k for a, b, k in self._pairs)
        biases = sum(
            self.layout_out.counts[r] * invariant_basis(self.group, r).shape[0]
            for r in self.layout_out.counts
            if str(r) in self.biases
        )
        return weights + biases

    # --- forward ----------------------------------------------------------------------------
    def _ref(self) -> torch.Tensor:
        for p in self.parameters():
            return p
        raise AssertionError("unreachable: __init__ rejects layers without parameters")

    def forward_groups(self, groups: Mapping[int, torch.Tensor]) -> dict[int, torch.Tensor]:
        """``{rank: (N, d**a, m_a)}`` -> ``{rank: (N, d**b, n_b)}`` (component-major groups)."""
        ref = next(iter(groups.values()))
        n_batch, dtype, device = ref.shape[0], ref.dtype, ref.device
        columns: dict[int, list[torch.Tensor]] = {}
        for r_in, r_out, k in self._pairs:
            x = groups[r_in]  # (N, d_in, m)
            scale = self._scales[(r_in, r_out)]
            if scale is None:
                t = torch.matmul(self._bases.get(f"{r_in}>{r_out}:t", dtype, device), x)  # (N, d_out*k, m)
            else:  # the basis is scale * I: no basis matmul (scale the small input, not the GEMM)
                t = x if scale == 1.0 else x * scale
            columns.setdefault(r_out, []).append(t.reshape(n_batch * self.layout_out.dim(r_out), -1))
        out = {}
        for r_out, n in self.layout_out.counts.items():
            d_out = self.layout_out.dim(r_out)
            if r_out in columns:  # one GEMM per output rank: (N d_out, sum_a k m_a) x (sum_a k m_a, n)
                ts = columns[r_out]
                t = ts[0] if len(ts) == 1 else torch.cat(ts, dim=1)
                y = torch.mm(t, self.weights[f"to{r_out}"]).reshape(n_batch, d_out, n)
            else:
                y = ref.new_zeros(n_batch, d_out, n)
            if str(r_out) in self.biases:
                y = y + self._bases.get(f"bias{r_out}", dtype, device) @ self.biases[str(r_out)]
            out[r_out] = y
        return out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(..., in_rep.size())`` -> ``(..., out_rep.size())`` (leading axes flattened internally)."""
        check_features(x, self.layout_in.size, self._ref(), type(self).__name__)
        return self.layout_out.from_groups(self.forward_groups(self.layout_in.to_groups(x)), x.shape[:-1])

    # --- dense views (tests, counting, debugging) ---------------------------------------------
    @torch.no_grad()
    def dense_weight(self) -> torch.Tensor:
        """The full ``(out.size(), in.size())`` weight in the source orders (never used in forward)."""
        ref = self._ref()
        lin, lout = self.layout_in, self.layout_out
        w = ref.new_zeros(lout.size, lin.size)
        for r_in, r_out, _ in self._pairs:
            basis = self._bases.get(f"{r_in}>{r_out}", ref.dtype, ref.device)
            block = torch.einsum("kco,kpq->opcq", self.block_weight(r_in, r_out), basis)
            (a0, a1), (b0, b1) = lout.offsets[r_out], lin.offsets[r_in]
            w[a0:a1, b0:b1] = block.reshape(a1 - a0, b1 - b0)
        return _unpermute(w, lout.perm, lin.perm)

    @torch.no_grad()
    def dense_bias(self) -> torch.Tensor:
        """The full ``(out.size(),)`` bias in the source order."""
        ref = self._ref()
        b = ref.new_zeros(self.layout_out.size)
        for r_out, (a0, a1) in self.layout_out.offsets.items():
            if str(r_out) in self.biases:
                inv = self._bases.get(f"bias{r_out}", ref.dtype, ref.device)  # (d_out, k_b)
                b[a0:a1] = (inv @ self.biases[str(r_out)]).T.reshape(-1)
        return _unpermute(b[:, None], self.layout_out.perm, None)[:, 0]

    def extra_repr(self) -> str:
        return f"{self.layout_in} -> {self.layout_out}, free_dim={self.free_dim}"


def _identity_scale(basis: np.ndarray) -> float | None:
    """``alpha`` when the basis is the single map ``alpha * I`` (then no basis matmul is needed)."""
    if basis.shape[0] != 1 or basis.shape[1] != basis.shape[2]:
        return None
    alpha = float(np.mean(np.diag(basis[0])))
    return alpha if np.abs(basis[0] - alpha * np.eye(basis.shape[1])).max() < 1e-14 else None


def _unpermute(w: torch.Tensor, perm_rows: np.ndarray | None, perm_cols: np.ndarray | None) -> torch.Tensor:
    """Grouped-order matrix -> source order (``W_src[perm[a], perm[b]] = W_grp[a, b]``)."""
    if perm_rows is not None:
        out = torch.empty_like(w)
        out[torch.as_tensor(perm_rows, device=w.device)] = w
        w = out
    if perm_cols is not None:
        out = torch.empty_like(w)
        out[:, torch.as_tensor(perm_cols, device=w.device)] = w
        w = out
    return w
