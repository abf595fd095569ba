"""parse_rep: e3nn Irreps strings, products, and errors that name what to write."""

import doctest
import importlib.util

import pytest
import torch

import eqcheck.representations.parse
import eqcheck.representations.products
from eqcheck.errors import InvalidArgument
from eqcheck.groups import O3, SO3, C, DirectProduct, E, S
from eqcheck.representations.parse import parse_rep
from eqcheck.representations.products import outer, pullback
from eqcheck.representations import irrep, vector


@pytest.mark.parametrize("mod", [eqcheck.representations.parse, eqcheck.representations.products])
def test_doctests(mod):
    r = doctest.testmod(mod)
    assert r.attempted > 0 and r.failed == 0


def test_e3nn_strings_natively():
    rep = parse_rep("O(3): 4x0e + 2x1o + 1x2e")
    assert rep.dim == 15 and str(rep) == "O(3): 4*0e+2*1o+2e"
    g = O3().element(degrees=40, axis=(0, 1, 1), parity=-1)
    m = rep(g)
    assert torch.allclose(m[4:7, 4:7], g.matrix) and torch.allclose(m[10:, 10:], irrep(O3(), 2, 1)(g))
    assert parse_rep("1x1o(z)", group=O3()).name == "1o(z)"
    assert parse_rep("SO(3): 2x1e").name == "2*irrep(1)"  # SO(3) drops the parity
    e = parse_rep("E(3): 0e + 1o")
    h = E(3).sample(1, generator=0)[0]
    assert torch.allclose(e(h)[1:, 1:], E(3).rotation_part(h).matrix)


@pytest.mark.skipif(importlib.util.find_spec("e3nn") is None, reason="needs e3nn")
def test_same_dimensions_and_order_as_e3nn():
    from e3nn import o3
    from interop.e3nn_float64 import e3nn_matrix

    for s in ["4x0e + 2x1o + 1x2e", "16x0e+8x1o+4x2e+2x3o", "1x0o + 3x1e"]:
        ir = o3.Irreps(s)
        ours = parse_rep(s, group=O3())
        assert ours.dim == ir.dim
        g = O3().element(degrees=25, axis=(1, 0, 2), parity=-1)
        assert (ours(g) - e3nn_matrix(ir, g.matrix)).abs().max() < 1e-12, s


def test_products():
    G = DirectProduct(S(3), SO3())
    rep = parse_rep("S3 x SO(3): [vector]x[vector] + [trivial]x[irrep(2)]")
    assert rep.dim == 9 + 5 and rep.group == G
    g = G.sample(1, generator=2)[0]
    assert torch.allclose(rep(g)[:9, :9], torch.kron(G.factor(g, 0).matrix, G.factor(g, 1).matrix))
    assert outer(None, vector(SO3()), group=G).dim == 3
    with pytest.raises(InvalidArgument, match="needs group="):
        outer(None, vector(SO3()))
    with pytest.raises(InvalidArgument, match="Euclidean"):
        pullback(vector(SO3()), SO3())


@pytest.mark.parametrize("text, match", [
    ("regular", "no group"),
    ("C8: irrep(9)", "frequency 0..4"),
    ("C8: blob", "unknown summand 'blob'"),
    ("C8: trivial + ", "empty summand"),
    ("Q8: trivial", "unknown group name"),
    ("O(3): irrep(1)", "with their parity"),
    ("SO(2): [trivial]x[trivial]", "outer product"),
])
def test_errors_name_the_fix(text, match):
    with pytest.raises(InvalidArgument, match=match.replace("(", "\\(").replace(")", "\\)").replace("[", "\\[").replace("]", "\\]").replace("+", "\\+")):
        parse_rep(text)
    assert parse_rep("trivial", group=C(4)).dim == 1
