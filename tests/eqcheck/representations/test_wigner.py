"""Real Wigner-D: a homomorphism into orthogonal matrices for every l; equal to e3nn's matrices
(where e3nn is installed) and to escnn's characters (basis-free), in both bases."""

import doctest
import importlib.util

import numpy as np
import pytest
import torch

import eqcheck.representations.wigner as W
from eqcheck.errors import InvalidArgument
from eqcheck.groups import SO3
from eqcheck.representations.wigner import real_spherical_harmonics, wigner_d

HAVE_E3NN = importlib.util.find_spec("e3nn") is not None


def test_doctest():
    r = doctest.testmod(W)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("polar", ["y", "z"])
@pytest.mark.parametrize("l", [0, 1, 2, 3, 5, 8])
def test_homomorphism_orthogonality_and_harmonics(l, polar):
    a, b = SO3().sample(2, generator=l)
    Da, Db, Dab = (wigner_d(l, g.matrix, polar) for g in (a, b, a * b))
    eye = torch.eye(2 * l + 1, dtype=torch.float64)
    assert (Da @ Db - Dab).abs().max() < 1e-12
    assert (Da.T @ Da - eye).abs().max() < 1e-12
    assert (wigner_d(l, torch.eye(3), polar) - eye).abs().max() < 1e-12
    # the defining property Y(R x) = D(R) Y(x), at points not used by the fit
    x = np.random.default_rng(l).standard_normal((7, 3))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    lhs = real_spherical_harmonics(l, x @ a.matrix.numpy().T, polar)
    rhs = real_spherical_harmonics(l, x, polar) @ Da.numpy().T
    assert np.abs(lhs - rhs).max() < 1e-12


def test_l1_bases():
    R = SO3().sample(1, generator=3)[0].matrix
    # exact by construction: wigner_d copies R for l = 1
    assert torch.equal(wigner_d(1, R), R)  # e3nn's basis: (x, y, z)
    P = torch.eye(3, dtype=torch.float64)[[1, 2, 0]]
    assert torch.allclose(wigner_d(1, R, "z"), P @ R @ P.T, atol=1e-15)  # textbook: (y, z, x)


def test_errors():
    with pytest.raises(InvalidArgument, match="0..20"):
        wigner_d(-1, torch.eye(3))
    with pytest.raises(InvalidArgument, match="3x3"):
        wigner_d(2, torch.eye(2))


@pytest.mark.skipif(not HAVE_E3NN, reason="e3nn not installed: the escnn character test below still runs")
def test_equals_e3nn_matrices():
    """e3nn's own Irrep.D_from_matrix, under float64 defaults (under float32 defaults e3nn's
    generators are float32 and its matrices only good to ~1e-6)."""
    from e3nn import o3
    from interop.e3nn_float64 import e3nn_matrix

    worst = 0.0
    for g in SO3().sample(6, generator=11):
        for l in range(7):
            worst = max(worst, (wigner_d(l, g.matrix) - e3nn_matrix(o3.Irrep(l, 1), g.matrix)).abs().max().item())
    print(f"max |D_eqcheck - D_e3nn| over l = 0..6: {worst:.3g}")
    assert worst < 1e-12, worst


def test_characters_equal_escnn():
    """escnn's SO(3) irreps use another basis; their traces (characters) are basis-free."""
    from escnn import group

    G = group.so3_group(4)
    for g in SO3().sample(4, generator=12):
        e = G.element(g.matrix.numpy(), param="MAT")
        for l in range(5):
            assert abs(np.trace(G.irrep(l)(e)) - torch.trace(wigner_d(l, g.matrix)).item()) < 1e-9
