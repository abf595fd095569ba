"""Parameter counts: stored tensor sizes, free dimensions (checked against emlp layer by layer) and
emlp.nn.pytorch's dense storage."""

from __future__ import annotations

from emlp.reps import Scalar, V

from eqhand.nn import (
    EMLP,
    EquivariantBilinear,
    EquivariantLinear,
    count_parameters,
    emlp_bilinear_dim,
    emlp_linear_dim,
)

from ._support import GROUPS


def test_counts_agree_with_emlp_layer_by_layer():
    G = GROUPS["SO(3)"]
    net = EMLP((3 * V)(G), (2 * V + Scalar)(G), hidden=(4 * V + V**2)(G), num_layers=1)
    count = count_parameters(net)
    linears = [m for m in net.modules() if isinstance(m, EquivariantLinear)]
    bilinears = [m for m in net.modules() if isinstance(m, EquivariantBilinear)]
    assert len(linears) == 2 and len(bilinears) == 1
    assert count.free_linear == sum(emlp_linear_dim(m.in_rep, m.out_rep) for m in linears)
    assert count.free_bilinear == emlp_bilinear_dim(bilinears[0].in_rep)
    assert count.stored == count.free == count.free_linear + count.free_bilinear
    # emlp.nn.pytorch: dense nn.Linear weights and biases, plus the bilinear coefficients
    dense = sum(m.layout_in.size * m.layout_out.size + m.layout_out.size for m in linears)
    assert count.dense_emlp == dense + count.free_bilinear
    assert count.dense_emlp > count.stored
    assert "free" in str(count) and count.as_dict()["free"] == count.free
