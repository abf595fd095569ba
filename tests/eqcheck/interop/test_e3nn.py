"""e3nn Irreps read directly (same matrices as e3nn's D_from_matrix) and module actions."""

import pytest
import torch

e3nn = pytest.importorskip("e3nn")
from e3nn import o3  # noqa: E402

import eqcheck  # noqa: E402
from eqcheck.actions import Pair, RepAction  # noqa: E402
from eqcheck.errors import InvalidArgument  # noqa: E402
from eqcheck.groups import O3, SO3, E  # noqa: E402
from eqcheck.actions import e3nn_actions  # noqa: E402
from eqcheck.interop.e3nn import from_e3nn, is_e3nn_irreps  # noqa: E402

from .e3nn_float64 import e3nn_matrix  # noqa: E402


def test_irreps_objects_and_strings():
    ir = o3.Irreps("4x0e + 2x1o + 1x2e")
    assert is_e3nn_irreps(ir) and not is_e3nn_irreps("4x0e")
    rep = from_e3nn(ir)
    assert rep.dim == ir.dim and rep.group == O3()
    g = O3().element(degrees=75, axis=(1, -1, 2), parity=-1)
    assert (rep(g) - e3nn_matrix(ir, g.matrix)).abs().max() < 1e-12
    assert RepAction(ir).dim == ir.dim and RepAction("O(3): 2x1o").dim == 6
    assert from_e3nn(ir, E(3)).group == E(3) and from_e3nn("1x1o", SO3()).group == SO3()
    with pytest.raises(InvalidArgument, match="expects an e3nn Irreps"):
        from_e3nn(3)


def test_module_actions_and_a_check():
    lin = o3.Linear("2x0e+1x1o", "1x0e+2x1o")
    a, b = e3nn_actions(lin)
    r = eqcheck.check_equivariance(lin, lin.irreps_in.randn(4, -1), a, b)
    assert r.passed and any(g.parity < 0 for g in r.group_elements)
    tp = o3.FullyConnectedTensorProduct("1x1o", "1x1o", "1x0e+1x1e")
    a2, _ = e3nn_actions(tp)
    assert isinstance(a2, Pair)
    with pytest.raises(InvalidArgument, match="no irreps_out"):
        e3nn_actions(torch.nn.Linear(2, 2))
