r"""Stage 4 of the paper (section 3.6): the SO(3)-equivariant decoder, 3D points -> mesh vertices.

An EMLP over SO(3) (:class:`eqhand.nn.EMLP`, gated nonlinearities and bilinear layers as in EMLP)
maps ``in_points`` vectors ``V`` to ``out_points`` vectors (954: the mesh's vertex positions in a
fixed order). Its hidden layers hold ``hidden_vectors`` copies of ``V`` and ``hidden_tensors``
copies of ``V (x) V`` (the authors' ``ch = 318 V + 10 V^2``), plus one scalar gate per copy. It
satisfies, for every rotation ``Q`` in SO(3) (not only rotations about z),

.. math::

    D(x\, Q^{\top}) = D(x)\, Q^{\top},

with points as rows: ``x`` of shape ``(B, in_points, 3)``, output ``(B, out_points, 3)``.

**No bias, no fixed template.** An SO(3)-equivariant map ``V -> V`` has no bias (``V`` has no
invariant vector), and more strongly ``D(0) = 0``: the decoder cannot add a fixed template mesh,
since a template would not rotate with the input. The design copes by *building the template from
the input vectors*: the bilinear layers and the ``V (x) V`` channels form invariants of the input
(inner products ``<x_i, x_j>``, traces, which feed the gates and the scalar channels, where biases
are allowed) and the output vertices are combinations of input vectors (and, through the
antisymmetric part of ``V (x) V``, of cross products ``x_i x x_j``) with invariant, learned
coefficients. A hand template is thus expressed in the frame that the input points span: with at
least two non-collinear input points any rotation of the template is reachable, and the mesh
rotates exactly with the input. Inputs must be centred on the rotation axis (root-relative
coordinates), because rotations act about the origin.

The authors' configuration is ``Decoder(318, 954, 318, 10, num_layers=2)``
(``EMLP(318 V -> 954 V, SO(3), ch=318 V + 10 V^2, num_layers=2)``: two gated blocks and the final
linear map, which may be the "three layers" of the paper's section 3.6), also this class's default
and :class:`eqhand.sizes.EqHandConfig`'s.

``in_rep = in_points * vector`` and ``out_rep = out_points * vector`` (eqcheck representations of
SO(3) on the flattened trailing axes; the EMLP is built from emlp's ``in_points * V`` and
``out_points * V``) are declared for eqcheck.

Example::

    >>> dec = Decoder(5, out_points=7, hidden_vectors=6, hidden_tensors=2, num_layers=2)
    >>> dec(torch.randn(2, 5, 3)).shape
    torch.Size([2, 7, 3])
"""

from __future__ import annotations

import torch
from emlp.groups import SO
from emlp.reps import V
from torch import nn

from eqcheck.groups import SO3
from eqcheck.representations import Representation, vector
from eqhand.sizes import EqHandConfig

from eqhand.nn import EMLP, TensorLayout
from eqhand.nn._checks import check_points
from eqhand.errors import UsageError

__all__ = ["Decoder"]


def _int_at_least(name: str, value: object, minimum: int) -> int:
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= minimum):
        raise UsageError(f"Decoder expected {name} to be an int >= {minimum}, got {value!r}")
    return value


class Decoder(nn.Module):
    """SO(3)-equivariant EMLP decoder ``in_points * V -> out_points * V``.

    **Arguments:**

    - ``in_points``: number of input 3D points (vectors).
    - ``out_points``: number of output vertices (954 for the hand mesh).
    - ``hidden_vectors``: ``V`` copies per hidden layer (paper: 318).
    - ``hidden_tensors``: ``V (x) V`` copies per hidden layer (paper: 10).
    - ``num_layers``: gated EMLP blocks before the final linear map (authors' code and default: 2).
    """

    def __init__(
        self,
        in_points: int,
        out_points: int = 954,
        hidden_vectors: int = 318,
        hidden_tensors: int = 10,
        num_layers: int = 2,
    ) -> None:
        super().__init__()
        self.in_points = _int_at_least("in_points", in_points, 1)
        self.out_points = _int_at_least("out_points", out_points, 1)
        self.hidden_vectors = _int_at_least("hidden_vectors", hidden_vectors, 1)
        self.hidden_tensors = _int_at_least("hidden_tensors", hidden_tensors, 0)
        self.num_layers = _int_at_least("num_layers", num_layers, 0)
        group = SO(3)
        self.group = group
        # declared in eqcheck's vocabulary; the EMLP is built from the same reps in emlp's
        self.in_rep: Representation = in_points * vector(SO3())
        self.out_rep: Representation = out_points * vector(SO3())
        self.emlp = EMLP(
            (in_points * V)(group),
            (out_points * V)(group),
            hidden=TensorLayout(group, {1: hidden_vectors, 2: hidden_tensors}),
            num_layers=num_layers,
        )

    @classmethod
    def from_config(cls, config: EqHandConfig) -> "Decoder":
        """The decoder of :class:`eqhand.sizes.EqHandConfig` ``config`` (its sizes alone)."""
        return cls(config.projection_points, config.out_points, hidden_vectors=config.decoder_hidden_vectors,
                   hidden_tensors=config.decoder_hidden_tensors, num_layers=config.decoder_layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, in_points, 3)`` -> ``(B, out_points, 3)``."""
        check_points(x, self.in_points, 3, next(self.parameters()), "Decoder")
        return self.emlp.forward_groups({1: x.transpose(1, 2)})[1].transpose(1, 2).contiguous()

    def extra_repr(self) -> str:
        return (
            f"in_points={self.in_points}, out_points={self.out_points}, hidden_vectors={self.hidden_vectors}, "
            f"hidden_tensors={self.hidden_tensors}, num_layers={self.num_layers}"
        )
