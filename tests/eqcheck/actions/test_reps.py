"""RepAction: eqcheck Representations and emlp Reps on the trailing axes, float64 either way."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings

from eqcheck.actions import PointsRotation, RepAction
from eqcheck.errors import InvalidArgument, ShapeMismatch
from eqcheck.groups import SO2, SO3, C
from eqcheck.representations import irrep, trivial, vector
from eqcheck.strategies import elements

emlp_reps = pytest.importorskip("emlp.reps")
emlp_groups = pytest.importorskip("emlp.groups")
V, Scalar = emlp_reps.V, emlp_reps.Scalar


def test_eqcheck_representation_on_the_last_axis():
    act = RepAction(2 * trivial(SO2()) + irrep(SO2(), 1))
    g = SO2().element(degrees=90)
    x = torch.tensor([[1.0, 2.0, 1.0, 0.0]])
    assert torch.allclose(act(g, x), torch.tensor([[1.0, 2.0, 0.0, 1.0]]), atol=1e-7)
    assert act.group == SO2() and act.always_exact and act.is_exact(g)


def test_trailing_shape_matches_points_rotation():
    act = RepAction(5 * vector(SO3()), shape=(5, 3))
    x = torch.randn(2, 5, 3, dtype=torch.float64)
    for g in SO3().sample(3, generator=0):
        assert torch.allclose(act(g, x), PointsRotation(SO3())(g, x), atol=1e-12)


def test_emlp_so2_matrices_are_the_standard_rotation():
    """emlp's SO(2) generator exponentiates to R(theta): the same counter-clockwise convention."""
    import scipy.linalg

    A = np.asarray(emlp_groups.SO(2).lie_algebra[0], dtype=np.float64)
    for t in (0.3, math.pi / 2, 2.0):
        assert np.allclose(scipy.linalg.expm(t * A), SO2().element(radians=t).matrix.numpy(), atol=1e-12)
    act = RepAction(V(emlp_groups.SO(2)))
    g = SO2().element(radians=0.3)
    assert torch.allclose(act.matrix(g), g.matrix, atol=1e-12)
    t2 = RepAction((V**2)(emlp_groups.SO(2)))
    assert torch.allclose(t2.matrix(g), torch.kron(g.matrix, g.matrix), atol=1e-12)
    x = torch.tensor([[1.0, 0.0]])
    assert torch.allclose(act(SO2().element(degrees=90), x), torch.tensor([[0.0, 1.0]]), atol=1e-7)


def test_emlp_sum_keeps_the_users_order():
    act = RepAction((V + Scalar)(emlp_groups.SO(2)))  # emlp prints it as V⁰+V
    g = SO2().element(radians=0.4)
    assert torch.allclose(act.matrix(g), torch.block_diag(g.matrix, torch.eye(1, dtype=torch.float64)), atol=1e-12)


def test_emlp_so3_rep_is_a_homomorphism_and_takes_planar_elements():
    rep = (V**2 + 2 * V + Scalar)(emlp_groups.SO(3))
    act = RepAction(rep)

    @settings(max_examples=6)
    @given(elements(SO3()), elements(SO3()))
    def check(a, b):
        assert (act.matrix(a) @ act.matrix(b) - act.matrix(a * b)).abs().max() < 1e-12

    check()
    planar = RepAction(V(emlp_groups.SO(3)), group=C(8))
    g = C(8).element(index=1)
    assert planar.group == C(8) and torch.allclose(planar.matrix(g), SO3().from_planar(g).matrix, atol=1e-12)
    verts = RepAction((4 * V)(emlp_groups.SO(3)), shape=(4, 3))
    x = torch.randn(3, 4, 3, dtype=torch.float64)
    assert torch.allclose(verts(g, x), PointsRotation(C(8))(g, x), atol=1e-12)


@pytest.mark.parametrize("x64", [False, True])
def test_float64_whether_or_not_jax_x64_is_on(x64):
    import jax

    before = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", x64)
    try:
        act = RepAction((V * V)(emlp_groups.SO(3)))
        g = SO3().element(radians=0.123, axis=(1.0, 2.0, 3.0))
        m = act.matrix(g)
        assert m.dtype == torch.float64
        assert (m - torch.kron(g.matrix, g.matrix)).abs().max() < 1e-13  # float32 would be ~1e-7
    finally:
        jax.config.update("jax_enable_x64", before)


def test_matrices_are_cached_per_element():
    act = RepAction((V**2)(emlp_groups.SO(3)))
    g = SO3().element(degrees=30)
    assert act.matrix(g) is act.matrix(SO3().element(degrees=30))


def test_emlp_cyclic_shift_group():
    act = RepAction(V(emlp_groups.Z(4)))
    assert act.group == C(4)
    g = C(4).element(index=1)
    # exact by construction: permutation matrices (products of 0 and 1)
    assert (act.matrix(g) @ act.matrix(g) - act.matrix(g * g)).abs().max() == 0
    # exact by construction: the identity's permutation matrix
    assert torch.equal(act.matrix(C(4).identity()), torch.eye(4, dtype=torch.float64))


def test_validation_messages():
    act = RepAction((3 * V)(emlp_groups.SO(3)), shape=(3, 3))
    with pytest.raises(ShapeMismatch, match=r"expected trailing shape \(3, 3\) .* got shape \(2, 3, 2\)"):
        act(SO3().identity(), torch.zeros(2, 3, 2))
    with pytest.raises(InvalidArgument, match="shape=\\(4, 3\\) holds 12 numbers but .* has dimension 9"):
        RepAction((3 * V)(emlp_groups.SO(3)), shape=(4, 3))
    with pytest.raises(InvalidArgument, match="is not bound to a group"):
        RepAction(V)
    with pytest.raises(InvalidArgument, match="elements of SO\\(3\\) do not embed into SO\\(2\\)"):
        RepAction(V(emlp_groups.SO(2)), group=SO3())
    with pytest.raises(InvalidArgument, match="expects an eqcheck Representation or an emlp Rep"):
        RepAction(torch.eye(3))
    with pytest.raises(InvalidArgument, match="floating-point"):
        RepAction(vector(SO2()))(SO2().identity(), torch.zeros(1, 2, dtype=torch.int64))
    with pytest.raises(InvalidArgument, match="does not embed into SO\\(2\\)"):
        RepAction(vector(SO2()))(SO3().element(degrees=10, axis=(1, 0, 0)), torch.zeros(1, 2))


def test_float64_for_sums_and_products_where_emlp_gives_float32():
    """emlp's LazyDirectSum rounds blocks to float32; the adapter stays exact to float64."""
    rep = (2 * V + V**2 + Scalar + V.T)(emlp_groups.SO(3))
    act = RepAction(rep)
    g = SO3().element(radians=3e-4)
    R_ = g.matrix
    expected = torch.block_diag(R_, R_, torch.kron(R_, R_), torch.eye(1, dtype=torch.float64), R_)
    # emlp's canonical order differs from the user's; compare as sets of blocks through the character
    m = act.matrix(g)
    assert abs(torch.trace(m) - torch.trace(expected)) < 1e-13
    assert (m @ m - act.matrix(g * g)).abs().max() < 1e-13
    assert (m.T @ m - torch.eye(m.shape[0], dtype=torch.float64)).abs().max() < 1e-13


def test_cross_check_against_emlp_catches_a_wrong_evaluation(monkeypatch):
    """Negative control: if the float64 evaluator were wrong, the first matrix raises."""
    import eqcheck.actions.reps as reps_module
    from eqcheck.errors import EqcheckError

    monkeypatch.setattr(reps_module, "_rho64", lambda rep, M: np.asarray(M).T)
    monkeypatch.setattr(reps_module, "_CROSS_CHECKED", set())  # the check runs once per rep
    act = RepAction(V(emlp_groups.SO(3)))
    with pytest.raises(EqcheckError, match="disagrees with emlp's rho_dense"):
        act.matrix(SO3().element(degrees=30, axis=(1, 1, 0)))


def test_large_sums_are_cross_checked_part_by_part(monkeypatch):
    """A wrong evaluation inside a large sum (954 V, the decoder's output) is still caught, through
    its summands, without evaluating emlp's dense 2862 x 2862 matrix."""
    import eqcheck.actions.reps as reps_module
    from eqcheck.errors import EqcheckError

    monkeypatch.setattr(reps_module, "_CROSS_CHECKED", set())
    real = reps_module._rho64
    monkeypatch.setattr(reps_module, "_rho64", lambda rep, M: real(rep, np.asarray(M).T))
    act = RepAction((954 * V)(emlp_groups.SO(3)))
    with pytest.raises(EqcheckError, match="disagrees with emlp's rho_dense"):
        act.matrix(SO3().element(degrees=30, axis=(1, 1, 0)))


def test_emlp_reflection_and_permutation_groups():
    """emlp O(3) reps are evaluated at O(3) elements, inversion included: an SO(3)-equivariant map
    built from the Levi-Civita tensor (a cross product) passes under SO(3) and fails under O(3)."""
    import emlp.groups as eg
    from emlp.reps import V
    from jax.experimental import enable_x64

    from eqcheck import check_equivariance
    from eqcheck.groups import O3, S
    from eqcheck.interop.emlp import eqcheck_group_of

    assert eqcheck_group_of(eg.O(3)) == O3() and eqcheck_group_of(eg.S(4)) == S(4)
    p = S(4).element(perm=(1, 2, 0, 3))
    # exact by construction: a copy of the same matrix, nothing computed
    assert torch.equal(RepAction(V(eg.S(4))).matrix(p), p.matrix)
    with enable_x64():
        basis = np.asarray(((V**2)(eg.SO(3)) >> V(eg.SO(3))).equivariant_basis(), dtype=np.float64)
    weight = torch.from_numpy(basis[:, 0].reshape(3, 9).copy())
    f = torch.nn.Linear(9, 3, bias=False).double()
    with torch.no_grad():
        f.weight.copy_(weight)
    x = torch.randn(4, 9, dtype=torch.float64)
    ok = check_equivariance(f, x, RepAction((V**2)(eg.SO(3))), RepAction(V(eg.SO(3))))
    bad = check_equivariance(f, x, RepAction((V**2)(eg.O(3))), RepAction(V(eg.O(3))), expected="failed")
    assert ok.passed and bad.status == "failed"
    assert all(g.parity < 0 for g, e in zip(bad.group_elements, bad.elements) if not e.passed)
