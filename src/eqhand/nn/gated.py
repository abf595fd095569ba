r"""EMLP's gated nonlinearity: scalars through swish, tensors scaled by sigmoid of a scalar gate.

The input is ``gated(rho) = rho ⊕ G·V^{(x)0}``: the representation ``rho`` plus one scalar gate
per non-scalar copy (``G = sum_{r>0} m_r``). In the grouped order the scalar block holds the
``m_0`` scalars of ``rho`` followed by the ``G`` gates (rank-1 copies first, then rank 2, ...).
The output is ``rho``:

.. math::

    y_{0,i} = s_i\,\sigma(s_i), \qquad
    y_{r,c} = \sigma(\gamma_{r,c})\, x_{r,c} \quad (r \ge 1),

with ``sigma`` the logistic function. Gates are invariant, so
``f(rho_gated(g) x) = rho(g) f(x)`` for every ``g``. Shapes: ``(..., gated(rho).size())`` ->
``(..., rho.size())``.

:func:`gate_gain` is the initialisation gain that keeps the second moment of a gated unit-normal
vector component at 1: the root of ``gamma**2 * E[sigmoid(gamma z)**2] = 1`` for ``z ~ N(0, 1)``
(computed by Gauss-Hermite quadrature, about 1.73).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, Mapping

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ._checks import check_features
from .layout import TensorLayout, as_layout

__all__ = ["GatedNonlinearity", "gate_gain", "gated"]


def gated(rep: Any, group: Any = None) -> TensorLayout:
    """``rep`` plus one scalar gate per non-scalar copy, in the grouped order (EMLP's ``gated``)."""
    return as_layout(rep, group).gated()


@lru_cache(maxsize=None)
def gate_gain() -> float:
    """Gain ``gamma`` with ``gamma**2 E[sigmoid(gamma z)**2] = 1``, ``z ~ N(0, 1)``."""
    z, w = np.polynomial.hermite_e.hermegauss(80)
    w = w / w.sum()

    def second_moment(gamma: float) -> float:
        return float(gamma**2 * np.sum(w / (1.0 + np.exp(-gamma * z)) ** 2))

    lo, hi = 1.0, 4.0  # second_moment(1) < 1 < second_moment(4); monotone in between
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if second_moment(mid) < 1.0 else (lo, mid)
    return 0.5 * (lo + hi)


class GatedNonlinearity(nn.Module):
    """Gated nonlinearity ``gated(rep) -> rep`` (see the module docstring).

    ``in_rep`` is the grouped emlp rep of ``gated(rep)``; ``out_rep`` is ``rep``.
    """

    def __init__(self, rep: Any, group: Any = None) -> None:
        super().__init__()
        self.layout_out: TensorLayout = as_layout(rep, group)
        self.layout_in: TensorLayout = self.layout_out.gated()
        self.in_rep = self.layout_in.to_emlp()
        self.out_rep = self.layout_out.to_emlp()

    def forward_groups(self, groups: Mapping[int, torch.Tensor]) -> dict[int, torch.Tensor]:
        """``{rank: (N, d**r, m)}`` of ``gated(rep)`` -> the same of ``rep`` (component-major)."""
        scalars = groups[0]  # (N, 1, m_0 + gates)
        m0 = self.layout_out.counts.get(0, 0)
        out: dict[int, torch.Tensor] = {}
        if m0:
            out[0] = F.silu(scalars[..., :m0])
        offset = m0
        for r, m in self.layout_out.counts.items():
            if r == 0:
                continue
            out[r] = groups[r] * torch.sigmoid(scalars[..., offset : offset + m])
            offset += m
        return {r: out[r] for r in self.layout_out.counts}

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(..., gated(rep).size())`` -> ``(..., rep.size())``."""
        check_features(x, self.layout_in.size, x, type(self).__name__)
        return self.layout_out.from_groups(self.forward_groups(self.layout_in.to_groups(x)), x.shape[:-1])

    def extra_repr(self) -> str:
        return f"{self.layout_in} -> {self.layout_out}"
