"""TensorLayout: reading emlp reps (order and permutation), rho against emlp, split/merge, errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from emlp.groups import GL, SO
from emlp.reps import Scalar, V

from eqhand.nn import RepError, TensorLayout

from ._support import GROUPS, rotations


@pytest.mark.parametrize("name", ["SO(2)", "SO(3)"])
def test_rho_matches_emlp_in_the_source_order(name):
    G = GROUPS[name]
    # scalars after vectors, V^2 before V, interleaved (V + scalar) copies: three source orders
    rep = (3 * V + 2 * Scalar + V**2 + V + 2 * (V + Scalar))(G)
    lay = TensorLayout.from_rep(rep)
    assert lay.size == rep.size() and lay.perm is not None
    for g in rotations(name, 1):
        ours = lay.rho(g).numpy()
        theirs = np.asarray(rep.rho_dense(g.numpy()), dtype=np.float64)
        assert np.abs(ours - theirs).max() < 1e-5  # emlp evaluates in float32 without jax x64
        assert np.abs(ours @ ours.T - np.eye(lay.size)).max() < 1e-12  # ours is exact


def test_counts_and_grouped_order():
    lay = TensorLayout.from_rep((3 * V + 2 * Scalar + V**2)(SO(3)))
    assert lay.counts == {0: 2, 1: 3, 2: 1}
    assert lay.offsets == {0: (0, 2), 1: (2, 11), 2: (11, 20)}
    assert lay.perm is not None and lay.grouped().perm is None
    assert lay.gated().counts == {0: 6, 1: 3, 2: 1}
    assert TensorLayout.of(SO(3), vectors=3, scalars=2) == TensorLayout(SO(3), {1: 3, 0: 2})


def test_split_merge_round_trip_with_permutation():
    lay = TensorLayout.from_rep((2 * V + Scalar + V**2)(SO(2)))
    x = torch.randn(5, lay.size)
    groups = lay.split(x)
    assert {r: tuple(t.shape) for r, t in groups.items()} == {0: (5, 1, 1), 1: (5, 2, 2), 2: (5, 1, 4)}
    # the scalar sits after the two vectors in the source order
    assert torch.equal(groups[0][:, 0, 0], x[:, 4])  # exact by construction: a permutation moves values, no arithmetic
    assert torch.equal(lay.merge(groups), x)  # exact by construction: a permutation moves values, no arithmetic


def test_errors_say_what_was_expected():
    with pytest.raises(RepError, match="orthogonal"):
        TensorLayout.from_rep((2 * V)(GL(2)))
    with pytest.raises(RepError, match="concrete"):
        TensorLayout.from_rep(2 * V)
    lay = TensorLayout.of(SO(3), vectors=2)
    with pytest.raises(ValueError, match=r"size 6 .*found shape \(4, 5\)"):
        lay.split(torch.zeros(4, 5))
    with pytest.raises(ValueError, match=r"\(3, 3\) group element"):
        lay.rho(torch.eye(2))
    with pytest.raises(RepError, match="non-negative"):
        TensorLayout(SO(3), {1: -1})
