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
from eqcheck.interop.e3nn import from_e3nn, is_e3nn_irreps, module_irreps  # noqa: E402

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


def test_module_irreps_read_as_e3nn_reads_them():
    from e3nn import nn

    assert module_irreps(o3.Linear("1x1o", "2x0e")) == (o3.Irreps("1x1o"), o3.Irreps("2x0e"))
    tp_in, _ = module_irreps(o3.FullyConnectedTensorProduct("2x1o", "1x1o", "1x0e"))
    assert tp_in == (o3.Irreps("2x1o"), o3.Irreps("1x1o"))
    assert module_irreps(o3.TensorSquare("1x1o"))[0] == o3.Irreps("1x1o")  # irreps_in first, as e3nn
    assert len(module_irreps(o3.ReducedTensorProducts("ij=ji", i="1o"))[0]) == 2
    assert module_irreps(nn.BatchNorm("1x0e + 1x1o")) == (o3.Irreps("1x0e + 1x1o"),) * 2
    assert len(module_irreps(nn.Extract("1x0e + 1x1o", ["1x1o", "1x0e"], [(1,), (0,)]))[1]) == 2
    assert module_irreps(torch.nn.Linear(2, 2)) is None


def test_zero_declaration_tensor_product_and_its_parity_twin():
    """issue 19: assert_equivariant(o3.FullyConnectedTensorProduct(...)) with no input and no
    actions runs and passes; its parity-broken twin fails with "inversion" in the message."""
    torch.manual_seed(0)
    tp = o3.FullyConnectedTensorProduct("2x1o", "1x1o", "1x0e + 1x1e")
    r = eqcheck.assert_equivariant(tp, record=False)
    assert r.group == "O(3)" and any(g.parity < 0 for g in r.group_elements)

    class Twin(torch.nn.Module):  # the same product declared with the wrong parities
        irreps_in1, irreps_in2, irreps_out = tp.irreps_in1, tp.irreps_in2, o3.Irreps("1x0o + 1x1o")

        def __init__(self):
            super().__init__()
            self.tp = tp

        def forward(self, x, y):
            return self.tp(x, y)

    with pytest.raises(AssertionError, match="inversion") as e:
        eqcheck.assert_equivariant(Twin(), record=False)
    assert "worst: O(3) (inversion" in str(e.value)
    with pytest.raises(InvalidArgument, match="e3nn `irreps_in` / `irreps_out`"):
        eqcheck.check_equivariance(torch.nn.Linear(3, 3), record=False)
