r"""Stage 2 of the paper (section 3.4): C_N regular fields on a latent grid -> SO(2) vectors.

The encoder's latent is a function on ``C_N x| Z_{n^2}``: ``c`` regular fields ``f_i`` on an
``n x n`` grid, on which a group element ``g`` acts by a fibre permutation and a pixel permutation,
``(g . f)(u) = rho_reg(g) f(g^{-1} u)``. The vector map :math:`V` satisfies

.. math::

    V(\rho_\mathrm{in}(g)\, f \circ \pi) = R(\theta_g)\, V(f)
    \quad \text{for every } g \in C_N \text{ and every pixel permutation } \pi,

where :math:`R(\theta)` is the standard counter-clockwise 2x2 rotation (math frame, y up) and
:math:`\theta_g = 2\pi k / N` for the element ``k``: escnn's ``irrep(1)``. So it is **exact** for all
eight C8 elements, including the odd multiples of 45 degrees, whatever the encoder does to pixels.

How (the three steps of section 3.4):

1. *Undo the base-space action*: a permutation-invariant pooling over the grid, ``p = mean_u f(u)``
   (or ``max``, or both). Any pixel permutation, the 90-degree rotations included, leaves ``p``
   unchanged, and ``p`` transforms by the fibre representation alone: ``p -> rho_reg(g) p``. The
   output order is therefore fixed, whatever permutation the encoder's transformation law applies.
2. *Read each field as a 2D vector through rho(g) in R^{2x2}*: the linear maps ``W`` with
   ``W rho_reg(g) = R(g) W`` (solved here numerically from escnn's own representation matrices,
   so escnn's channel order and angle are matched by construction) form a 2-dimensional space per
   regular field, ``W = a B_1 + b B_2``; for C8 it is spanned by ``W e_j = R(2 pi j / 8) w`` for
   ``w`` in R^2 (``j`` the channel of the group element ``j``). ``(a, b)`` are learnable.
3. Optionally mix: ``out_vectors`` outputs, each a learnable combination of all fields' maps
   (``2 * fields * pools`` free parameters per output vector; still exactly equivariant). Each
   regular field holds one copy of ``rho_1``, so ``c`` fields and ``P`` poolings carry ``2 c P``
   numbers of frequency 1: more output vectors than ``c P`` are linear combinations of those (the
   ``paper`` preset's 256 vectors from 8 fields span a 16-dimensional space).

The authors' code instead keeps one vector per latent pixel (256 = 8 x 8 pixels x 4 field pairs),
rotating each group slice back with nearest interpolation: its output order then depends on the
pixel permutation, and it is exact only at multiples of 90 degrees. Pooling avoids both.

Shapes: input a ``GeometricTensor`` of ``in_type`` or a tensor ``(B, in_type.size, n, n)``;
output ``(B, out_vectors, 2)`` (x right, y up). ``in_type`` (escnn ``FieldType``: fields on the grid)
and ``out_rep`` (eqcheck ``out_vectors * irrep(1)`` of SO(2)) are declared for eqcheck.

Example::

    >>> from escnn import gspaces, nn as enn
    >>> gs = gspaces.rot2dOnR2(8)
    >>> vm = VectorMap(enn.FieldType(gs, 4 * [gs.regular_repr]))
    >>> vm(torch.randn(2, 32, 3, 3)).shape
    torch.Size([2, 4, 2])
"""

from __future__ import annotations

import functools
import math
from typing import Literal

import numpy as np
import torch
from escnn import gspaces
from escnn import nn as enn

from eqcheck.groups import SO2
from eqcheck.representations import Representation, irrep
from eqhand.sizes import EqHandConfig
from eqhand.errors import UsageError

__all__ = ["VectorMap", "latent_type", "rho1_basis"]

Pool = Literal["mean", "max", "mean+max"]
_POOLS = {"mean": ("mean",), "max": ("max",), "mean+max": ("mean", "max")}


def latent_type(order: int, fields: int) -> enn.FieldType:
    """``fields`` regular fields of C_order on the grid: the encoder's latent, this map's input."""
    gspace = gspaces.rot2dOnR2(N=order)
    return enn.FieldType(gspace, fields * [gspace.regular_repr])


def rho1_basis(field_type: enn.FieldType) -> list[np.ndarray]:
    """Per field, the basis ``(r, 2, d_f)`` of the maps ``W`` with ``W rho_f(g) = irrep1(g) W`` for all g.

    Solved from escnn's representation matrices by averaging over the (finite) group; each basis
    is orthonormal in the Frobenius inner product. A regular C_N field gives ``r = 2``.
    """
    group = field_type.fibergroup
    if not (group.order() > 2 and hasattr(group, "irrep")):
        raise UsageError(f"the vector map needs a finite rotation group C_N with N >= 3, got {group}")
    rho1 = group.irrep(1)
    if rho1.size != 2:
        raise ValueError(f"expected a 2-dimensional irrep(1) for {group}, got size {rho1.size}")
    elements = list(group.elements)
    bases = []
    for i, rep in enumerate(field_type.representations):
        d = rep.size
        # Linear operator X -> mean_g R(g) X rho(g)^T on R^{2 x d}; its image is Hom_G(rho, irrep1).
        op = np.zeros((2 * d, 2 * d))
        for g in elements:
            op += np.kron(rho1(g), rep(g))  # vec(R X rho^T) = (R kron rho) vec(X), row-major vec
        op /= len(elements)
        u, s, _ = np.linalg.svd(op)
        rank = int((s > 1e-6).sum())
        if rank == 0:
            raise ValueError(
                f"field {i} ({rep.name}) has no frequency-1 component, so no equivariant map to a 2D "
                f"vector exists; use regular fields (or fields that contain irrep(1))"
            )
        basis = u[:, :rank].T.reshape(rank, 2, d)
        bases.append(basis)
    return bases


class VectorMap(torch.nn.Module):
    r"""C_N regular fields on a grid -> ``out_vectors`` SO(2) vectors (identity in the module docstring).

    **Arguments:**

    - ``in_type``: the encoder's ``out_type`` (escnn ``FieldType``; regular fields of C_N).
    - ``out_vectors``: number of output vectors; ``None`` gives one vector per (field, pooling).
    - ``pool``: the permutation-invariant function over the grid: ``"mean"`` (default), ``"max"``
      or ``"mean+max"`` (max needs permutation fibre representations, e.g. regular fields).
    - ``learnable``: learn the coefficients of the equivariant maps (default) or keep them fixed
      at the first basis element (only with ``out_vectors=None``).
    """

    def __init__(
        self,
        in_type: enn.FieldType,
        out_vectors: int | None = None,
        *,
        pool: Pool = "mean",
        learnable: bool = True,
    ) -> None:
        super().__init__()
        if not isinstance(in_type, enn.FieldType):
            raise TypeError(f"`in_type` must be an escnn FieldType (the encoder's out_type), got {type(in_type).__name__}")
        if pool not in _POOLS:
            raise UsageError(f"`pool` must be one of {sorted(_POOLS)}, got {pool!r}")
        if "max" in _POOLS[pool]:
            bad = [r.name for r in in_type.representations if "pointwise" not in r.supported_nonlinearities]
            if bad:
                raise UsageError(
                    f"pool={pool!r} takes a channel-wise max, which commutes only with permutation "
                    f"representations; fields {bad} are not; use pool='mean'"
                )
        if out_vectors is not None and (not isinstance(out_vectors, int) or out_vectors < 1):
            raise UsageError(f"`out_vectors` must be a positive int or None, got {out_vectors!r}")
        if not learnable and out_vectors is not None:
            raise UsageError("learnable=False fixes one map per field: use it with out_vectors=None")
        self.in_type = in_type
        self.pool = pool
        self._pools = _POOLS[pool]
        n_pools = len(self._pools)

        # The embedded basis: E[b] is a (2, C) matrix that reads field f's slice (zeros elsewhere).
        blocks, owner = [], []
        start = 0
        for f, basis in enumerate(rho1_basis(in_type)):
            d = basis.shape[-1]
            for b in basis:
                e = np.zeros((2, in_type.size))
                e[:, start : start + d] = b * math.sqrt(2)  # rows of unit norm: unit gain per component
                blocks.append(e)
                owner.append(f)
            start += d
        # Kept in float64 whatever the module's dtype (cast at use): a float32 copy would limit a
        # float64 equivariance check to about 1e-8.
        basis = torch.tensor(np.stack(blocks), dtype=torch.float64)  # (nb, 2, C)
        self.register_buffer("basis", basis, persistent=False)
        nb = basis.shape[0]
        n_fields = len(in_type)

        if out_vectors is None:
            # One vector per (pool, field), from that field's own basis: one coefficient per
            # (pool, basis element), placed by a fixed 0/1 matrix (stored = free parameters).
            self.out_vectors = n_pools * n_fields
            placement = torch.zeros(self.out_vectors, n_pools * nb)
            init = torch.zeros(n_pools * nb)
            for p in range(n_pools):
                seen = set()
                for b, f in enumerate(owner):
                    placement[p * n_fields + f, p * nb + b] = 1.0
                    if f not in seen:  # start at the first basis element of each field
                        init[p * nb + b] = 1.0
                        seen.add(f)
            self.register_buffer("placement", placement, persistent=False)
        else:
            self.out_vectors = out_vectors
            self.placement = None
            init = torch.randn(out_vectors, n_pools * nb) / math.sqrt(n_pools * n_fields)
        if learnable:
            self.coefficients = torch.nn.Parameter(init)
        else:
            self.register_buffer("coefficients", init)

    @classmethod
    def from_config(cls, config: EqHandConfig) -> "VectorMap":
        """The vector map of :class:`eqhand.sizes.EqHandConfig` ``config`` (its sizes alone)."""
        return cls(latent_type(config.order, config.latent_fields), config.vectors, pool=config.vector_pool)

    @functools.cached_property
    def out_rep(self) -> Representation:
        """eqcheck ``out_vectors * irrep(1)`` of SO(2) (``"SO(2): 4*irrep(1)"``): the output ``(B, out_vectors, 2)``."""
        return self.out_vectors * irrep(SO2(), 1)

    def _apply(self, fn, recurse=True):
        # Keep the solved basis in float64 through .float() / .half() (device moves still apply).
        basis = self.basis
        out = super()._apply(fn, recurse)
        if self.basis.dtype != torch.float64:
            self.basis = basis.to(device=self.basis.device)
        return out

    def weight(self) -> torch.Tensor:
        """The equivariant linear map after pooling: ``(out_vectors, 2, pools * C)``."""
        coef = self.coefficients if self.placement is None else self.placement * self.coefficients
        n_pools, nb = len(self._pools), self.basis.shape[0]
        coef = coef.reshape(self.out_vectors, n_pools, nb)
        w = torch.einsum("opb,bic->oipc", coef, self.basis.to(coef.dtype))
        return w.reshape(self.out_vectors, 2, n_pools * self.in_type.size)

    def forward(self, x: torch.Tensor | enn.GeometricTensor) -> torch.Tensor:
        """``(B, C, n, n)`` latent -> ``(B, out_vectors, 2)`` SO(2) vectors (math frame)."""
        if isinstance(x, enn.GeometricTensor):
            if x.type != self.in_type:
                raise ValueError(f"expected a GeometricTensor of type {self.in_type}, got {x.type}")
            x = x.tensor
        if not isinstance(x, torch.Tensor) or x.dim() != 4 or x.shape[1] != self.in_type.size:
            shape = tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__
            raise ValueError(
                f"expected a latent (B, {self.in_type.size}, n, n) of {len(self.in_type)} fields, got {shape}; "
                f"feed the encoder's output (its out_type must equal this map's in_type)"
            )
        flat = x.flatten(2)  # (B, C, n*n): pixel order is irrelevant from here on
        pooled = [flat.mean(-1) if p == "mean" else flat.amax(-1) for p in self._pools]
        pooled = torch.cat(pooled, dim=-1)  # (B, pools * C)
        w = self.weight().to(pooled.dtype)
        return torch.einsum("oic,bc->boi", w, pooled)
