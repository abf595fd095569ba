"""eqcheck.representations: homomorphism, orthogonality, escnn's orderings, sums and products."""

import doctest
import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import eqcheck.representations as R
from eqcheck.errors import InvalidArgument
from eqcheck.groups import O2, O3, SO2, SO3, C, D, DirectProduct, E, S
from eqcheck.representations import Representation, direct_sum, irrep, parse_rep, regular, tensor, trivial, vector
from eqcheck.strategies import elements

ATOL = 1e-12


def homomorphism_error(rep, a, b):
    """max |rho(a) rho(b) - rho(ab)| and max |rho(a)^T rho(a) - I|."""
    hom = (rep(a) @ rep(b) - rep(a * b)).abs().max().item()
    orth = (rep(a).T @ rep(a) - torch.eye(rep.dim, dtype=torch.float64)).abs().max().item()
    return hom, orth


REPS = [
    trivial(C(8)), regular(C(8)), regular(C(5)), irrep(C(8), 1), irrep(C(8), 3), irrep(C(8), 4), irrep(C(5), 2),
    vector(C(4)), 2 * trivial(C(8)) + irrep(C(8), 2) + regular(C(8)),
    irrep(SO2(), 0), irrep(SO2(), 1), irrep(SO2(), 3), 3 * irrep(SO2(), 1) + trivial(SO2()),
    tensor(irrep(SO2(), 1), irrep(SO2(), 2)),
    irrep(SO3(), 0), irrep(SO3(), 1), vector(SO3()) + 2 * trivial(SO3()), tensor(vector(SO3()), vector(SO3())),
    irrep(SO3(), 2), irrep(SO3(), 3, polar="z"), irrep(O3(), 1), irrep(O3(), 1, 1), irrep(O3(), 2, -1), irrep(O3(), 0, -1),
    irrep(D(4), 1), irrep(D(4), 2, -1), irrep(D(4), 0, -1), irrep(D(5), 2), regular(D(3)), irrep(O2(), 3), vector(O2()),
    vector(S(4)), regular(S(3)), vector(E(3)), irrep(E(3), 2, 1), vector(DirectProduct(SO3(), S(3))),
]


@pytest.mark.parametrize("module", [R, R.base, R.irreps])
def test_doctest(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("rep", REPS, ids=lambda r: f"{r.group.name}:{r.name}")
def test_homomorphism_and_orthogonality(rep):
    @settings(max_examples=15)
    @given(elements(rep.group), elements(rep.group))
    def check(a, b):
        m = rep(a)
        assert m.dtype == torch.float64 and m.shape == (rep.dim, rep.dim)
        hom, orth = homomorphism_error(rep, a, b)
        assert hom < ATOL and orth < ATOL
        assert torch.allclose(rep(rep.group.identity()), torch.eye(rep.dim, dtype=torch.float64), atol=ATOL)
    check()


def test_homomorphism_check_catches_a_broken_representation():
    """Negative control: R(theta + 0.1) is orthogonal but not a homomorphism."""
    G = SO2()
    bad = Representation(G, 2, lambda g: G.element(radians=g.radians + 0.1).matrix, "shifted")
    hom, orth = homomorphism_error(bad, G.element(degrees=30), G.element(degrees=60))
    assert orth < ATOL and hom > 0.05
    # and a transposed irrep mixed with the right one breaks the homomorphism of frequency 1 vs 2
    mixed = Representation(G, 2, lambda g: (irrep(G, 1)(g) if g.radians < 1 else irrep(G, 2)(g)), "mixed")
    assert homomorphism_error(mixed, G.element(radians=0.6), G.element(radians=0.6))[0] > 0.1


def test_regular_matches_escnn_ordering():
    from escnn import gspaces

    for N in (2, 3, 4, 8):
        gs = gspaces.rot2dOnR2(N)
        ours = regular(C(N))
        for g in C(N).elements():
            theirs = torch.as_tensor(gs.regular_repr(gs.fibergroup.element(g.index)), dtype=torch.float64)
            assert torch.allclose(ours(g), theirs, atol=1e-9), (N, g.label)


def test_irreps_match_escnn():
    from escnn import gspaces

    gs = gspaces.rot2dOnR2(8)
    for k in range(5):
        for g in C(8).elements():
            theirs = torch.as_tensor(gs.fibergroup.irrep(k)(gs.fibergroup.element(g.index)), dtype=torch.float64)
            assert torch.allclose(irrep(C(8), k)(g), theirs, atol=1e-9), (k, g.label)
    so2 = gspaces.rot2dOnR2(-1, maximum_frequency=3).fibergroup
    for k in range(4):
        for t in (0.3, 1.0, 2.5):
            theirs = torch.as_tensor(so2.irrep(k)(so2.element(t)), dtype=torch.float64)
            assert torch.allclose(irrep(SO2(), k)(SO2().element(radians=t)), theirs, atol=1e-9), (k, t)


def test_regular_permutes_and_has_the_regular_character():
    rho = regular(C(8))
    for g in C(8).elements():
        m = rho(g)
        assert ((m == 0) | (m == 1)).all() and (m.sum(0) == 1).all()
        assert rho.character(g) == (8 if g.is_identity else 0)
    # rho(k) e_0 = e_k: the basis vector of the identity goes to that of g
    assert rho(C(8).element(index=3))[:, 0].argmax().item() == 3


def test_vector_is_the_defining_matrix_and_irrep1():
    g = SO2().element(degrees=30)
    assert torch.equal(vector(SO2())(g), g.matrix)  # exact by construction: a copy of the same matrix, nothing computed
    assert torch.allclose(irrep(SO2(), 1)(g), g.matrix, atol=1e-15)
    h = C(8).element(index=1)
    assert torch.allclose(irrep(C(8), 1)(h), h.matrix, atol=1e-15)
    assert irrep(C(8), 4)(h).item() == pytest.approx(-1.0, abs=1e-15) and irrep(C(8), 4).dim == 1  # cos(pi), computed


def test_direct_sums_and_multiplicities():
    G = C(8)
    rho = 2 * trivial(G) + irrep(G, 1) + regular(G)
    assert rho.dim == 12 and rho.name == "2*trivial+irrep(1)+regular"
    assert rho.describe() == "2 trivial (dim 1) + 1 irrep(1) (dim 2) + 1 regular (dim 8) of C8"
    g = G.element(index=3)
    expected = torch.block_diag(torch.eye(2, dtype=torch.float64), irrep(G, 1)(g), regular(G)(g))
    assert torch.equal(rho(g), expected)  # exact by construction: the same blocks, copied into place
    four = 4 * regular(G)
    assert four.dim == 32 and four.name == "4*regular" and len(four.flat_parts()) == 4
    assert (regular(G) * 2).dim == 16
    assert direct_sum(four, trivial(G)).name == "4*regular+trivial"


def test_planar_elements_reach_so3_reps_by_rz():
    g = C(8).element(index=2)
    assert torch.allclose(vector(SO3())(g), SO3().from_planar(g).matrix, atol=1e-15)
    assert torch.allclose(irrep(SO2(), 1)(g), g.matrix, atol=1e-15)


@given(st.integers(1, 4))
def test_tensor_product_is_kron(k):
    G = SO2()
    g = G.element(radians=0.7)
    assert torch.allclose(tensor(irrep(G, 1), irrep(G, k))(g), torch.kron(irrep(G, 1)(g), irrep(G, k)(g)))


def test_invalid_representations():
    with pytest.raises(InvalidArgument, match="regular\\(group\\) needs a finite group, got SO\\(2\\)"):
        regular(SO2())
    with pytest.raises(InvalidArgument, match="C8 has irreps of frequency 0..4, got k=5"):
        irrep(C(8), 5)
    with pytest.raises(InvalidArgument, match="degree l of an SO\\(3\\) irrep must be in 0..20"):
        irrep(SO3(), 21)
    with pytest.raises(InvalidArgument, match="irrep frequency must be >= 0"):
        irrep(SO2(), -1)
    with pytest.raises(InvalidArgument, match="all representations must be of one group, got C8"):
        trivial(C(8)) + trivial(C(4))
    with pytest.raises(InvalidArgument, match="multiplicity must be an integer >= 1"):
        0 * trivial(C(8))
    with pytest.raises(InvalidArgument, match="does not embed into C4"):
        regular(C(4))(C(8).element(index=1))
    assert math.isclose(irrep(SO2(), 2).character(SO2().element(degrees=45)), 0.0, abs_tol=1e-15)


def test_str_round_trips_through_parse():
    """``parse_rep(str(rep))`` has the same matrices, for every rep above (the one
    vocabulary in which stages declare their in_rep / out_rep)."""
    for rep in REPS:
        back = parse_rep(str(rep))
        assert back.dim == rep.dim and str(back) == str(rep), str(rep)
        for g in rep.group.sample(3, generator=1) + rep.group.special_elements()[:3]:
            assert torch.allclose(back(g), rep(g), atol=1e-12), (str(rep), g.label)
