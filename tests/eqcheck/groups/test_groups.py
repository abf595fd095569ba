"""eqcheck.groups: the group axioms, parametrisations, Haar sampling, labels and embeddings."""

import dataclasses
import doctest
import math
import pickle

import pytest
import torch
from hypothesis import given, settings

import eqcheck.groups.base
import eqcheck.groups.cyclic
import eqcheck.groups.so2
import eqcheck.groups.so3
from eqcheck.errors import EqcheckError, InvalidArgument
from eqcheck.groups import SO2, SO3, C, embed
from eqcheck.strategies import elements

GROUPS = [C(1), C(4), C(8), SO2(), SO3()]
ATOL = 1e-12


def close(a, b):
    """Elements equal as rotations (matrices within 1e-12)."""
    return torch.allclose(a.matrix, b.matrix, atol=ATOL, rtol=0)


@pytest.mark.parametrize("mod", [eqcheck.groups.base, eqcheck.groups.cyclic, eqcheck.groups.so2, eqcheck.groups.so3])
def test_doctests(mod):
    result = doctest.testmod(mod)
    assert result.attempted > 0 and result.failed == 0


def test_factories_are_cached_and_validated():
    assert C(8) is C(8) and SO2() is SO2() and SO3() is SO3()
    assert C(8) != C(4) and C(8) == pickle.loads(pickle.dumps(C(8)))
    for bad in (0, -3, 2.5, True):
        with pytest.raises(InvalidArgument, match="N must be"):
            C(bad)


def _axioms(G):
    @settings(report_multiple_bugs=False)
    # the identity is a group element like any other here (C1 has no other)
    @given(elements(G, identity=True), elements(G, identity=True), elements(G, identity=True))
    def check(a, b, c):
        e = G.identity()
        assert close(G.compose(G.compose(a, b), c), G.compose(a, G.compose(b, c)))  # associativity
        assert close(G.compose(a, e), a) and close(G.compose(e, a), a)  # identity
        assert close(G.compose(a, G.inverse(a)), e) and close(G.compose(G.inverse(a), a), e)  # inverse
        # the defining matrix is a homomorphism into the rotations
        assert torch.allclose((a * b).matrix, a.matrix @ b.matrix, atol=ATOL, rtol=0)
        m = a.matrix
        assert torch.allclose(m.T @ m, torch.eye(G.matrix_size, dtype=torch.float64), atol=ATOL)
        assert abs(torch.linalg.det(m).item() - 1) < ATOL
        if G.is_finite:  # exact, not approximate, for finite groups
            assert (a * b) * c == a * (b * c) and (a * a.inverse()).is_identity
    check()


@pytest.mark.parametrize("G", GROUPS, ids=lambda G: G.name)
def test_group_axioms(G):
    _axioms(G)


def test_axiom_check_catches_a_broken_group():
    """Negative control: a group whose compose drops the second factor fails the axioms."""
    class Broken(type(C(8))):
        def _compose_keys(self, a, b):
            return a

    with pytest.raises(AssertionError):
        _axioms(Broken(8))


def test_cyclic_elements_and_parametrisations():
    G = C(8)
    els = G.elements()
    assert [g.index for g in els] == list(range(8)) and els[0].is_identity
    assert len(set(els)) == 8 and G.order == 8 and G.is_finite
    assert G.element(index=9) == G.element(index=1) == G.element(degrees=45) == G.element(radians=math.pi / 4)
    assert G.element(degrees=-90) == G.element(index=6)
    assert G.element(matrix=G.element(index=3).matrix) == G.element(index=3)
    assert [g.label for g in G.special_elements()] == ["C8[0] (0°)", "C8[2] (90°)", "C8[4] (180°)", "C8[6] (270°)"]
    assert G.element(index=1).label == "C8[1] (45°)" and C(16).element(index=1).label == "C16[1] (22.5°)"
    with pytest.raises(InvalidArgument, match=r"not a multiple of 360/8 = 45 degrees \(off by 5 degrees\)"):
        G.element(degrees=50)
    with pytest.raises(InvalidArgument, match="needs exactly one of"):
        G.element(index=1, degrees=45)
    with pytest.raises(InvalidArgument, match="unknown parametrisation quaternion="):
        G.element(quaternion=(1, 0, 0, 0))


def test_elements_are_frozen_and_hashable():
    g = C(8).element(index=3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.key = 4
    assert {g, C(8).element(index=3), C(8).element(index=4)} == {g, C(8).element(index=4)}
    q = SO3().element(quaternion=(0.5, 0.5, 0.5, 0.5))
    assert SO3().element(quaternion=(-0.5, -0.5, -0.5, -0.5)) == q  # q and -q: one rotation
    assert hash(SO3().element(quaternion=(-1, -1, -1, -1))) == hash(q)
    assert pickle.loads(pickle.dumps(q)) == q
    assert g != SO2().element(degrees=135)  # same angle, different groups


def test_continuous_groups_have_no_element_list():
    for G in (SO2(), SO3()):
        with pytest.raises(EqcheckError, match="is infinite"):
            G.elements()


def test_so2_parametrisations():
    G = SO2()
    g = G.element(degrees=30)
    assert g.label == "SO(2) (30°)" and abs(g.radians - math.pi / 6) < 1e-15
    assert G.element(radians=-math.pi / 2) == G.element(degrees=270)
    assert abs(G.element(matrix=g.matrix).radians - g.radians) < 1e-15
    assert G.element(radians=2 * math.pi).is_identity and G.element(radians=1e-13).is_identity
    assert not G.element(radians=1e-9).is_identity
    with pytest.raises(EqcheckError, match="has no index"):
        g.index
    with pytest.raises(InvalidArgument, match="det=-1"):
        G.element(matrix=torch.diag(torch.tensor([1.0, -1.0])))


@given(elements(SO3()))
def test_so3_matrix_quaternion_round_trip(g):
    h = SO3().element(matrix=g.matrix)
    assert close(g, h)
    assert all(abs(a - b) < 1e-9 for a, b in zip(h.quaternion, g.quaternion)) or h.quaternion[0] < 1e-9


def test_so3_parametrisations_and_labels():
    G = SO3()
    rz = G.element(degrees=90)  # about z by default
    expected = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    assert torch.allclose(rz.matrix, expected, atol=1e-15)
    assert rz.label == "SO(3) (90° about z)" and abs(rz.radians - math.pi / 2) < 1e-15
    rx = G.element(degrees=90, axis=(2, 0, 0))
    assert rx.radians is None and rx.label == "SO(3) (90° about x)"
    assert G.identity().label == "SO(3) (0°)" and G.identity().radians == 0.0
    assert len(G.special_elements()) == 10
    with pytest.raises(InvalidArgument, match="a det of -1 is a reflection"):
        G.element(matrix=-torch.eye(3))
    with pytest.raises(InvalidArgument, match="axis must be a finite non-zero 3-vector"):
        G.element(radians=1.0, axis=(0, 0, 0))


def test_sampling_is_reproducible_and_sized():
    for G in GROUPS:
        a, b = G.sample(5, generator=3), G.sample(5, generator=torch.Generator().manual_seed(3))
        assert a == b and len(a) == 5 and all(g in G for g in a)
        assert G.sample(0) == []
    with pytest.raises(InvalidArgument, match="generator must be None, an int seed or a torch.Generator"):
        SO3().sample(2, generator="seed")


def _mean_cos_angle(rotations):
    # For Haar SO(3) the angle has density (1 - cos t)/pi on [0, pi], so E[cos t] = -1/2.
    return sum((torch.trace(g.matrix).item() - 1) / 2 for g in rotations) / len(rotations)


def test_so3_sampling_is_haar():
    rotations = SO3().sample(4000, generator=0)
    mean_matrix = torch.stack([g.matrix for g in rotations]).mean(0)
    assert mean_matrix.abs().max() < 0.05  # E[R] = 0
    assert abs(_mean_cos_angle(rotations) + 0.5) < 0.03
    # Negative control: uniform axis and uniform angle is not Haar; the same statistic sees it.
    gen = torch.Generator().manual_seed(0)
    naive = [SO3().element(radians=math.pi * float(torch.rand(1, generator=gen)), axis=torch.randn(3, generator=gen).tolist())
             for _ in range(4000)]
    assert abs(_mean_cos_angle(naive) + 0.5) > 0.3


def test_cyclic_and_so2_sampling_are_uniform():
    counts = torch.bincount(torch.tensor([g.index for g in C(4).sample(4000, generator=1)]), minlength=4)
    assert (counts - 1000).abs().max() < 120
    angles = torch.tensor([g.radians for g in SO2().sample(4000, generator=1)])
    assert angles.min() >= 0 and angles.max() < 2 * math.pi and abs(angles.mean().item() - math.pi) < 0.1


def test_canonical_embedding():
    g = C(8).element(index=2)
    assert embed(g, SO2()) == SO2().from_planar(g) == SO2().element(degrees=90)
    rz = SO3().from_planar(g)
    assert close(rz, SO3().element(degrees=90, axis=(0, 0, 1)))
    assert torch.allclose(rz.matrix[:2, :2], g.matrix, atol=1e-15)
    assert C(8).coerce(C(4).element(index=1)) == C(8).element(index=2)
    assert C(8).coerce(SO2().element(degrees=135)) == C(8).element(index=3)
    with pytest.raises(InvalidArgument, match=r"C8\[1\] \(45°\) of C8, which does not embed into C4"):
        C(4).coerce(C(8).element(index=1))
    with pytest.raises(InvalidArgument, match="does not embed into SO\\(2\\)"):
        SO2().coerce(SO3().element(degrees=90, axis=(1, 0, 0)))
    with pytest.raises(InvalidArgument, match="expected a group element of C8"):
        C(8).coerce(3)
    with pytest.raises(InvalidArgument, match="compose: second argument: expected an element of C8"):
        C(8).compose(C(8).identity(), C(4).identity())
    assert C(4).embeds_into(C(8)) and not C(8).embeds_into(C(4)) and C(8).embeds_into(SO3())
    assert SO2().embeds_into(SO3()) and not SO3().embeds_into(SO2())


def test_power():
    g = C(8).element(index=3)
    assert g ** 3 == C(8).element(index=1) and g ** -1 == g.inverse() and (g ** 0).is_identity
