"""EMLP layers whose equivariance constraints emlp solves once, at construction; the forward and
backward passes are plain torch (any device, float32 or float64, torch autograd).

* :mod:`.layout`: a representation as multiplicities of tensor powers ``V^{(x) r}``.
* :mod:`.basis`: equivariant bases ``Hom_G(V^{(x) a}, V^{(x) b})`` from emlp, cached on disk.
* :mod:`.linear`, :mod:`.bilinear`, :mod:`.gated`: EMLP's three layer kinds.
* :mod:`.emlp`: the EMLP stack. :mod:`.params`: parameter counts.

Every module satisfies ``f(rho_in(g) x) = rho_out(g) f(x)`` and declares ``in_rep`` / ``out_rep``
(emlp reps on the flattened trailing feature axis).
"""

from .basis import BasisCacheWarning, BasisError, basis_cache_dir, hom_basis, invariant_basis
from .bilinear import EquivariantBilinear
from .emlp import EMLP, EMLPBlock
from .gated import GatedNonlinearity, gate_gain, gated
from .layout import RepError, TensorLayout, as_layout
from .linear import EquivariantLinear
from .params import ParameterCount, count_parameters, emlp_bilinear_dim, emlp_linear_dim

__all__ = [
    "EMLP",
    "BasisCacheWarning",
    "BasisError",
    "EMLPBlock",
    "EquivariantBilinear",
    "EquivariantLinear",
    "GatedNonlinearity",
    "ParameterCount",
    "RepError",
    "TensorLayout",
    "as_layout",
    "basis_cache_dir",
    "count_parameters",
    "emlp_bilinear_dim",
    "emlp_linear_dim",
    "gate_gain",
    "gated",
    "hom_basis",
    "invariant_basis",
]
