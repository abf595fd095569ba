r"""Stage 3 of the paper (section 3.5): the SO(2)-equivariant 3D projection, 2D vectors -> 3D points.

An EMLP over SO(2) (:class:`eqhand.nn.EMLP`) maps ``in_vectors`` copies of ``rho_1`` (the standard
representation ``V``, math frame: x right, y up) to ``out_points`` copies of ``rho_1 ⊕ rho_0``
(``T1 + T0``); point ``i`` is read as ``(x, y)`` from the i-th vector and ``z`` from the i-th
scalar. The stage satisfies

.. math::

    P(x\, R(\theta)^{\top}) = P(x)\, R_z(\theta)^{\top} \qquad \forall \theta,

with ``x`` of shape ``(B, in_vectors, 2)`` (points as rows), ``R(theta)`` the counter-clockwise
2x2 rotation and ``R_z(theta) = diag(R(theta), 1)``. Rotations act about the origin, so inputs must
be centred on the rotation axis (the vector map's outputs are). Unlike the decoder, this stage can
carry biases: in the scalar (``z``) outputs and in the gates, not in the ``(x, y)`` outputs
(``rho_1`` has no invariant vector).

The authors' configuration is ``Projection3D(256, 318, hidden=512, num_layers=2)``, i.e.
``EMLP(256 V -> 318 V + 318 scalars, SO(2), ch=512 V, num_layers=2)``.

Shapes: ``(B, in_vectors, 2) -> (B, out_points, 3)``. ``in_rep = in_vectors * irrep(1)`` and
``out_rep = out_points * (irrep(1) + trivial)`` (eqcheck representations of SO(2), on the
flattened trailing axes; ``out_rep`` interleaves ``(x, y, z)`` per point, which is also emlp's
order for ``out_points * (V + Scalar)``, the reps the EMLP is built from).

Example::

    >>> proj = Projection3D(4, 6, hidden=8)
    >>> proj(torch.randn(2, 4, 2)).shape
    torch.Size([2, 6, 3])
"""

from __future__ import annotations

import torch
from emlp.groups import SO
from emlp.reps import V
from torch import nn

from eqcheck.groups import SO2
from eqcheck.representations import Representation, irrep, trivial
from eqhand.sizes import EqHandConfig

from eqhand.nn import EMLP, TensorLayout
from eqhand.nn._checks import check_points
from eqhand.errors import UsageError

__all__ = ["Projection3D"]


def _positive_int(name: str, value: object, minimum: int = 1) -> int:
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= minimum):
        raise UsageError(f"Projection3D expected {name} to be an int >= {minimum}, got {value!r}")
    return value


class Projection3D(nn.Module):
    """SO(2)-equivariant ``rho_1 -> rho_1 + rho_0`` EMLP, reshaped into 3D points.

    **Arguments:**

    - ``in_vectors``: number of input 2D vectors (``rho_1`` copies).
    - ``out_points``: number of output 3D points.
    - ``hidden``: ``rho_1`` copies in each hidden layer (plus as many scalar gates); paper: 512.
    - ``num_layers``: gated EMLP blocks before the final linear map; paper: 2.
    """

    def __init__(self, in_vectors: int, out_points: int, hidden: int = 512, num_layers: int = 2) -> None:
        super().__init__()
        self.in_vectors = _positive_int("in_vectors", in_vectors)
        self.out_points = _positive_int("out_points", out_points)
        self.hidden = _positive_int("hidden", hidden)
        self.num_layers = _positive_int("num_layers", num_layers, minimum=0)
        group = SO(2)
        self.group = group
        # declared in eqcheck's vocabulary; the EMLP is built from the same reps in emlp's
        self.in_rep: Representation = in_vectors * irrep(SO2(), 1)
        self.out_rep: Representation = out_points * (irrep(SO2(), 1) + trivial(SO2()))
        self.emlp = EMLP(
            (in_vectors * V)(group),
            TensorLayout(group, {0: out_points, 1: out_points}),
            hidden=TensorLayout(group, {1: hidden}),
            num_layers=num_layers,
        )

    @classmethod
    def from_config(cls, config: EqHandConfig) -> "Projection3D":
        """The projection of :class:`eqhand.sizes.EqHandConfig` ``config`` (its sizes alone)."""
        return cls(config.vector_count, config.projection_points, hidden=config.projection_hidden,
                   num_layers=config.projection_layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, in_vectors, 2)`` -> ``(B, out_points, 3)``."""
        check_points(x, self.in_vectors, 2, next(self.parameters()), "Projection3D")
        out = self.emlp.forward_groups({1: x.transpose(1, 2)})  # {0: (B, 1, P), 1: (B, 2, P)}
        return torch.cat([out[1], out[0]], dim=1).transpose(1, 2).contiguous()

    def extra_repr(self) -> str:
        return (
            f"in_vectors={self.in_vectors}, out_points={self.out_points}, hidden={self.hidden}, "
            f"num_layers={self.num_layers}"
        )
