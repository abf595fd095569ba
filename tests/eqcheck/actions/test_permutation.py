"""Node, edge and edge-index permutations: actions of S_n that agree with each other."""

import doctest

import pytest
import torch
from hypothesis import given, settings

import eqcheck.actions.permutation
import eqcheck.actions.product
from eqcheck.actions.permutation import EdgeIndexPermutation, EdgePermutation, NodePermutation
from eqcheck.actions.product import ProductAction
from eqcheck.actions.translation import Positions
from eqcheck.errors import InvalidArgument, ShapeMismatch
from eqcheck.groups import SO3, DirectProduct, S
from eqcheck.strategies import elements


@pytest.mark.parametrize("mod", [eqcheck.actions.permutation, eqcheck.actions.product])
def test_doctests(mod):
    r = doctest.testmod(mod)
    assert r.attempted > 0 and r.failed == 0


@settings(max_examples=30, deadline=None)
@given(elements(S(5)), elements(S(5)))
def test_laws_and_consistency(p, q):
    x = torch.randn(2, 5, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    A = torch.randn(5, 5, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(2))
    N, Ed = NodePermutation(S(5)), EdgePermutation(S(5))
    # exact by construction: a permutation moves values, no arithmetic
    assert torch.equal(N(p, N(q, x)), N(p * q, x)) and torch.equal(Ed(p, Ed(q, A)), Ed(p * q, A))
    # node j moves to p(j): the permutation matrix on the node axis
    assert torch.allclose(N(p, x), torch.einsum("ij,bjc->bic", p.matrix, x))
    # adjacency built from positions permutes like an edge tensor
    adj = lambda y: torch.cdist(y, y)  # noqa: E731
    assert torch.allclose(adj(N(p, x)), EdgePermutation(S(5), axes=(-2, -1))(p, adj(x)))
    # an edge list relabelled by p describes the permuted adjacency
    ei = torch.tensor([[0, 1, 3], [2, 4, 0]])
    M = torch.zeros(5, 5)
    M[ei[0], ei[1]] = 1
    M2 = torch.zeros(5, 5)
    pei = EdgeIndexPermutation(S(5))(p, ei)
    M2[pei[0], pei[1]] = 1
    # exact by construction: a permutation moves values, no arithmetic
    assert torch.equal(M2, EdgePermutation(S(5), axes=(-2, -1))(p, M))


def test_product_action_on_molecules():
    G = DirectProduct(SO3(), S(4))
    act = ProductAction(Positions(SO3()), NodePermutation(S(4)))
    x = torch.randn(4, 3, dtype=torch.float64)
    g, h = G.sample(2, generator=3)
    assert torch.allclose(act(g, act(h, x)), act(g * h, x), atol=1e-12)
    assert act.always_exact


def test_errors():
    with pytest.raises(InvalidArgument, match="symmetric group"):
        NodePermutation(SO3())
    with pytest.raises(ShapeMismatch, match="expected 5 nodes on axis -2, got 4"):
        NodePermutation(S(5)).validate(torch.zeros(4, 3))
    with pytest.raises(InvalidArgument, match="integer tensor"):
        EdgeIndexPermutation(S(3)).validate(torch.zeros(2, 3))
    with pytest.raises(ShapeMismatch, match="0..2"):
        EdgeIndexPermutation(S(3)).validate(torch.tensor([[0, 3]]))
    with pytest.raises(InvalidArgument, match="at least two"):
        ProductAction(NodePermutation(S(3)))
