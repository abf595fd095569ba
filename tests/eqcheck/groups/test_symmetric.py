"""S_n: composition of permutations, matrices, cycles, sign, uniform sampling, listing limits."""

import doctest
import math

import pytest
import torch

import eqcheck.groups.symmetric
from eqcheck.errors import EqcheckError, InvalidArgument
from eqcheck.groups import S

from .axioms import check_axioms


def test_doctest():
    r = doctest.testmod(eqcheck.groups.symmetric)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("n", [1, 3, 5, 12])
def test_axioms(n):
    check_axioms(S(n))


def test_listing_and_sign():
    els = S(4).elements()
    assert len(els) == 24 == S(4).order and els[0].is_identity and len(set(els)) == 24
    assert sum(g.parity for g in els) == 0  # half even, half odd
    assert all(g.parity == round(torch.linalg.det(g.matrix).item()) for g in els)
    with pytest.raises(EqcheckError, match="too many to list"):
        S(9).elements()
    assert S(30).order == math.factorial(30)


def test_matrix_moves_node_j_to_p_j():
    g = S(3).element(perm=(2, 0, 1))
    e = torch.eye(3, dtype=torch.float64)
    # exact by construction: a permutation matrix times a basis vector (0 and 1)
    assert torch.equal(g.matrix @ e[:, 0], e[:, 2])
    assert S(3).cycles(g) == [(0, 2, 1)] and g.label == "S3 (0 2 1)"
    assert S(5).element(cycles=[(0, 1), (2, 3, 4)]).key == (1, 0, 3, 4, 2)


def test_errors_name_the_fix():
    with pytest.raises(InvalidArgument, match="not a permutation of 0..2"):
        S(3).element(perm=(0, 0, 1))
    with pytest.raises(InvalidArgument, match="distinct"):
        S(3).element(cycles=[(0, 1), (1, 2)])


def test_uniform_sampling():
    s = S(3).sample(6000, generator=0)
    idx = {g.key: i for i, g in enumerate(S(3).elements())}
    counts = torch.bincount(torch.tensor([idx[g.key] for g in s]), minlength=6).double() / 6000
    assert (counts - 1 / 6).abs().max() < 0.03
    assert S(3).coerce(S(2).element(perm=(1, 0))).key == (1, 0, 2)
