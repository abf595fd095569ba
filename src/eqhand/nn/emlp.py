r"""An EMLP stack ``rep_in -> hidden -> ... -> rep_out`` with torch-native layers.

Same architecture as ``emlp.nn.pytorch.EMLP`` (Finzi et al. 2021): ``num_layers`` blocks

.. math::

    h \mapsto \mathrm{gate}\big(\ell(h) + \mathrm{bilinear}(\ell(h))\big),
    \qquad \ell: \rho_{k} \to \mathrm{gated}(\rho_{k+1}),

then a final equivariant linear map to ``rep_out``. Each piece is equivariant, so the stack is:

.. math::

    \mathrm{EMLP}(\rho_{in}(g)\,x) = \rho_{out}(g)\,\mathrm{EMLP}(x)\quad \forall g\in G .

The constraint solving happens once, at construction (:mod:`eqhand.nn.basis`, cached on disk); the
forward and backward passes are plain torch (no jax call), on any device and dtype.

Shapes: ``(..., rep_in.size()) -> (..., rep_out.size())``, in the orders the emlp reps were
written. Hidden representations are kept in emlp's canonical (grouped) order.

Example::

    >>> from emlp.reps import V
    >>> from emlp.groups import SO
    >>> net = EMLP((4 * V)(SO(3)), (2 * V)(SO(3)), hidden=(8 * V + V**2)(SO(3)), num_layers=2)
    >>> net(torch.randn(5, 12)).shape
    torch.Size([5, 6])
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import torch
from torch import nn

from ._checks import check_features
from .bilinear import EquivariantBilinear
from .gated import GatedNonlinearity, gate_gain
from .layout import RepError, TensorLayout, as_layout
from .linear import EquivariantLinear

__all__ = ["EMLP", "EMLPBlock"]


class EMLPBlock(nn.Module):
    """``rep_in -> rep_out``: equivariant linear to ``gated(rep_out)``, plus bilinear, then gates."""

    def __init__(self, rep_in: Any, rep_out: Any, *, group: Any = None, generator: torch.Generator | None = None):
        super().__init__()
        layout_out = as_layout(rep_out, group)
        gated_out = layout_out.gated()
        self.linear = EquivariantLinear(rep_in, gated_out, group=group, gain=gate_gain(), generator=generator)
        self.bilinear = EquivariantBilinear(gated_out, generator=generator)
        self.nonlinearity = GatedNonlinearity(layout_out)
        self.in_rep = self.linear.in_rep
        self.out_rep = self.nonlinearity.out_rep

    def forward_groups(self, groups: Mapping[int, torch.Tensor]) -> dict[int, torch.Tensor]:
        """Component-major groups ``{rank: (N, d**r, m)}`` in and out (see :mod:`.layout`)."""
        lin = self.linear.forward_groups(groups)
        bil = self.bilinear.forward_groups(lin)
        return self.nonlinearity.forward_groups({r: lin[r] + bil[r] for r in lin})

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(..., in_rep.size())`` -> ``(..., out_rep.size())``."""
        layout_in = self.linear.layout_in
        check_features(x, layout_in.size, next(self.parameters()), type(self).__name__)
        out = self.forward_groups(layout_in.to_groups(x))
        return self.nonlinearity.layout_out.from_groups(out, x.shape[:-1])


class EMLP(nn.Module):
    """Equivariant MLP with layers solved by emlp and run in torch (see the module docstring).

    **Arguments:**

    - ``rep_in``, ``rep_out``: emlp ``Rep`` s (concrete, or abstract with ``group=``) or layouts.
    - ``hidden``: the hidden representation (emlp ``Rep`` or layout), or one per layer.
    - ``num_layers``: number of gated blocks (emlp's ``num_layers``); ``0`` gives one linear map.
    - ``group``: the emlp group, when the reps are abstract.
    - ``generator``: optional ``torch.Generator`` for a reproducible initialisation.
    """

    def __init__(
        self,
        rep_in: Any,
        rep_out: Any,
        hidden: Any,
        num_layers: int = 2,
        *,
        group: Any = None,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        if not (isinstance(num_layers, int) and num_layers >= 0):
            raise ValueError(f"expected num_layers to be a non-negative int, found {num_layers!r}")
        self.layout_in: TensorLayout = as_layout(rep_in, group)
        self.layout_out: TensorLayout = as_layout(rep_out, group)
        if isinstance(hidden, Sequence) and not isinstance(hidden, (str, TensorLayout)):
            hiddens = [as_layout(h, group).grouped() for h in hidden]
            if len(hiddens) != num_layers:
                raise ValueError(f"expected {num_layers} hidden reps (one per layer), found {len(hiddens)}")
        else:
            hiddens = [as_layout(hidden, group).grouped()] * num_layers
        for lay in hiddens:
            if lay.group != self.layout_in.group:
                raise RepError(f"expected hidden reps over {self.layout_in.group}, found one over {lay.group}")
        self.group = self.layout_in.group
        self.hidden_layouts = hiddens
        reps = [self.layout_in, *hiddens]
        blocks: list[nn.Module] = [EMLPBlock(a, b, generator=generator) for a, b in zip(reps, reps[1:])]
        blocks.append(EquivariantLinear(reps[-1], self.layout_out, generator=generator))
        self.network = nn.Sequential(*blocks)
        self.in_rep = self.layout_in.to_emlp()
        self.out_rep = self.layout_out.to_emlp()

    def forward_groups(self, groups: Mapping[int, torch.Tensor]) -> dict[int, torch.Tensor]:
        """Component-major groups ``{rank: (N, d**r, m)}`` of ``rep_in`` -> those of ``rep_out``.

        The layers are chained through their ``forward_groups`` (no flattening in between), so
        forward hooks on the inner layers do not fire; hook the EMLP itself.
        """
        for layer in self.network:
            groups = layer.forward_groups(groups)
        return groups

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(..., rep_in.size())`` -> ``(..., rep_out.size())``."""
        check_features(x, self.layout_in.size, next(self.parameters()), type(self).__name__)
        return self.layout_out.from_groups(self.forward_groups(self.layout_in.to_groups(x)), x.shape[:-1])

    def extra_repr(self) -> str:
        return f"{self.layout_in} -> {self.layout_out}, {len(self.hidden_layouts)} gated blocks"
