"""The vertex -> joint regressor (eqhand.hand.joints): sparse, non-negative, convex rows, exact on the
procedural hand, equivariant under similarities and the mirror, versioned by the topology hash."""

import numpy as np
import pytest
import torch

from eqhand.hand import template
from eqhand.hand.handedness import mirror_points
from eqhand.hand.joints import (JointRegressor, _procedural_hands, adapt_regressor, default_regressor, fit_regressor,
                           regressor_residual_mm)


@pytest.fixture(scope="module")
def reg():
    return default_regressor()


def test_default_regressor_is_sparse_convex_and_exact_on_held_out_hands(reg):
    assert reg.weights.shape == (21, 954) and (reg.weights >= 0).all()
    assert np.allclose(reg.weights.sum(1), 1.0)
    assert max(len(s) for s in reg.support) <= 12  # sparse
    assert reg.topology_hash == template().topology_hash()
    v, j = _procedural_hands(40, seed=123, n_vertices=954)  # other hands than the fit's
    res = regressor_residual_mm(reg, v, j)
    assert res["mean_mm"] < 0.01 and res["max_mm"] < 0.1


def test_regressor_commutes_with_similarities_and_the_mirror(reg):
    v, _ = _procedural_hands(2, seed=5, n_vertices=954)
    q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))
    t = np.array([10.0, -20.0, 400.0])
    assert np.allclose(reg(1.3 * v @ q.T + t), 1.3 * reg(v) @ q.T + t, atol=1e-9)
    assert np.allclose(reg(mirror_points(v)), mirror_points(reg(v)), atol=1e-12)
    vt = torch.from_numpy(v).float()
    out = reg(vt)
    assert out.dtype == torch.float32 and out.shape == (2, 21, 3)
    assert torch.allclose(out.double(), torch.from_numpy(reg(v)), atol=1e-3)


def test_serialisation_round_trip_and_topology_check(reg):
    d = reg.to_dict()
    back = JointRegressor.from_dict(d)
    # exact by construction: a stored copy read back
    assert np.array_equal(back.weights, reg.weights) and back.topology_hash == reg.topology_hash
    torch.save(d, "/dev/null")  # plain lists, strings: loads with weights_only=True
    with pytest.raises(ValueError, match="topology"):
        reg.check(topology_hash="0" * 64)
    with pytest.raises(ValueError, match="958"):
        reg(np.zeros((1, 958, 3)))
    with pytest.raises(ValueError, match="format"):
        JointRegressor.from_dict({"format": "other"})
    with pytest.raises(ValueError, match="non-negative"):
        JointRegressor(-np.ones((21, 5)) / 5, "x")


def test_adapting_to_another_joint_definition_is_measured(reg):
    # a dataset whose knuckles (MCPs) sit 10 mm closer to the wrist: the adapted regressor learns it
    v, j = _procedural_hands(60, seed=9, n_vertices=954)
    other = j.copy()
    for k in (5, 9, 13, 17):
        d = other[:, k] - other[:, 0]
        other[:, k] -= 10.0 * d / np.linalg.norm(d, axis=-1, keepdims=True)
    adapted, res = adapt_regressor(v, other, reg.topology_hash)
    assert res["n_heldout"] == 9
    assert res["default_mean_mm"] > 1.5  # 4 of 21 joints 10 mm off
    assert res["mean_mm"] < 0.3 * res["default_mean_mm"]
    assert adapted.source == "adapted"


def test_fit_errors():
    with pytest.raises(ValueError, match="21, 3"):
        fit_regressor(np.zeros((2, 10, 3)), np.zeros((2, 20, 3)), "x")


def test_the_old_path_is_the_same_module():
    """``eqhand.joints`` (before issue 22) resolves to ``eqhand.hand.joints`` itself (eqhand._MOVED)."""
    import eqhand.hand.joints as new
    import eqhand.joints as old

    assert old is new and old.default_regressor is default_regressor
