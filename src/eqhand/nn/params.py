r"""Parameter counts of EMLP modules, two ways, plus what ``emlp.nn.pytorch`` would store.

* ``stored``: the sizes of the module's parameter tensors (``sum(p.numel())``).
* ``free``: the dimension of the equivariant solution spaces the layers span, read from the bases
  (:mod:`eqhand.nn.basis`): ``sum_{a,b} n_b m_a k_ab`` plus the invariant bias dimensions for each
  :class:`~eqhand.nn.linear.EquivariantLinear`, and the coefficient count of each
  :class:`~eqhand.nn.bilinear.EquivariantBilinear`. It is split into ``free_linear`` and
  ``free_bilinear``. For these layers ``stored == free`` by construction (the coefficients are the
  free parameters); the two are computed independently, so a test can compare them, and
  :func:`emlp_linear_dim` / :func:`emlp_bilinear_dim` give emlp's own figures for the same reps.
* ``dense_emlp``: what ``emlp.nn.pytorch`` stores for the same layers: a dense ``nn.Linear``
  (``out*in + out``) per linear layer, whose weight it projects onto the equivariant subspace at
  every step, and ``bilinear_weights`` coefficients per bilinear layer.

The paper's Table 3 figures (reshaper 1.11 M, decoder 0.52 M) match ``free_linear`` of the authors'
configurations (1.113 M and 0.529 M): the free dimension of the linear layers, bilinear
coefficients not counted.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from torch import nn

from .bilinear import EquivariantBilinear
from .layout import as_layout
from .linear import EquivariantLinear

__all__ = ["ParameterCount", "count_parameters", "emlp_bilinear_dim", "emlp_linear_dim"]


@dataclass(frozen=True)
class ParameterCount:
    """Parameter counts of one module (see the module docstring)."""

    stored: int
    free_linear: int
    free_bilinear: int
    dense_emlp: int

    @property
    def free(self) -> int:
        return self.free_linear + self.free_bilinear

    def as_dict(self) -> dict[str, int]:
        return {**asdict(self), "free": self.free}

    def __str__(self) -> str:
        m = 1e6
        return (
            f"stored {self.stored / m:.3f} M | free {self.free / m:.3f} M (linear {self.free_linear / m:.3f} M"
            f" + bilinear {self.free_bilinear / m:.3f} M) | emlp.nn.pytorch dense {self.dense_emlp / m:.3f} M"
        )


def count_parameters(module: nn.Module) -> ParameterCount:
    """Count ``module``'s parameters the ways listed in the module docstring."""
    free_linear = free_bilinear = dense = 0
    for sub in module.modules():
        if isinstance(sub, EquivariantLinear):
            free_linear += sub.free_dim
            n_in, n_out = sub.layout_in.size, sub.layout_out.size
            dense += n_out * n_in + n_out
        elif isinstance(sub, EquivariantBilinear):
            free_bilinear += sub.free_dim
            dense += sub.free_dim
    stored = sum(p.numel() for p in module.parameters())
    return ParameterCount(stored=stored, free_linear=free_linear, free_bilinear=free_bilinear, dense_emlp=dense)


def emlp_linear_dim(rep_in: Any, rep_out: Any, group: Any = None, *, bias: bool = True) -> int:
    """emlp's free dimension of a linear layer: ``(rep_in >> rep_out).equivariant_basis()`` columns,
    plus ``rep_out.equivariant_basis()`` columns for the bias. Slow for wide reps (seconds)."""
    rin = as_layout(rep_in, group).to_emlp()
    rout = as_layout(rep_out, group).to_emlp()
    dim = int((rin >> rout).equivariant_basis().shape[-1])
    return dim + (int(rout.equivariant_basis().shape[-1]) if bias else 0)


def emlp_bilinear_dim(rep_in: Any, rep_out: Any = None, group: Any = None) -> int:
    """emlp's coefficient count of ``BiLinear(rep_in, rep_out)`` (``bilinear_weights``)."""
    from emlp.reps import bilinear_weights

    rin = as_layout(rep_in, group).to_emlp()
    rout = rin if rep_out is None else as_layout(rep_out, group).to_emlp()
    return int(bilinear_weights(rout, rin)[0])
