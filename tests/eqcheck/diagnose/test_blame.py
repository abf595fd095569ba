"""trace_equivariance: per-layer errors in order, and the first module that breaks."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from controls import VectorBias, escnn_c8_stack
from eqcheck import C, ImageRotation, InvalidArgument, RepAction, SO2, TraceResult, irrep, trace_equivariance

# eqcheck's own unit tests: their deliberately broken functions are no claim about the project.
pytestmark = pytest.mark.eqcheck_no_record


def _img(s=17, b=2, seed=0):
    return torch.rand(b, 1, s, s, generator=torch.Generator().manual_seed(seed))


def _broken_field_module(field_type):
    from escnn import nn as enn

    class UnconstrainedOnFields(enn.EquivariantModule):
        """Claims in_type -> in_type but mixes channels with a free conv."""

        def __init__(self, ft):
            super().__init__()
            self.in_type = self.out_type = ft
            torch.manual_seed(11)
            self.conv = nn.Conv2d(ft.size, ft.size, 3, padding=1)

        def forward(self, x):
            return enn.GeometricTensor(self.conv(x.tensor), self.out_type)

        def evaluate_output_shape(self, input_shape):
            return input_shape

    return UnconstrainedOnFields(field_type)


def _stack_with_break():
    from escnn import nn as enn

    net = escnn_c8_stack()
    layers = list(net.children())
    broken = _broken_field_module(layers[1].out_type)
    return enn.SequentialModule(layers[0], layers[1], broken, layers[2], layers[3], layers[4])


def test_escnn_stack_names_the_first_broken_layer():
    net = _stack_with_break()
    r = trace_equivariance(net, _img(), C(8).element(index=2))
    names = [l.module for l in r.layers]
    assert names == ["0", "1", "2", "3", "4", "5", "(model)"]  # finish order, the stack last
    assert r.first_failure == "2"
    assert [l.status for l in r.layers[:2]] == ["passed", "passed"]
    assert all(l.status == "failed" for l in r.layers[2:])
    assert r.layer("2").rel_error > 1e3 * r.layer("1").rel_error
    assert r.layer("1").local_status == "passed" and r.layer("2").local_status == "failed"
    assert r.layer("3").local_status == "passed"  # R2Conv itself is fine: the blame is local
    assert "2.conv" in r.skipped  # ran, has no representation, not compared


def test_healthy_escnn_stack_has_no_failure():
    r = trace_equivariance(escnn_c8_stack(), _img(), C(8).element(index=6))
    assert r.first_failure is None
    assert all(l.status == "passed" and l.exact for l in r.layers)


def test_approximate_elements_get_the_approximate_tolerance():
    r = trace_equivariance(escnn_c8_stack(), _img(), C(8).element(index=1))
    assert all(l.exact is False for l in r.layers)
    assert all(l.tolerance.metric == "norm" for l in r.layers)


class Centroid(nn.Module):
    """Intensity centroid of an image ``(B, C, S, S)`` as a math-frame vector ``(B, 2)`` (x right,
    y up, origin at the image centre): rotates with the image by ``R(theta)``."""

    in_rep = ImageRotation(C(8))
    out_rep = RepAction(irrep(SO2(), 1))

    def forward(self, h):
        w = h.relu().sum(1) + 1e-3
        s = h.shape[-1]
        c = (s - 1) / 2
        idx = torch.arange(s, dtype=h.dtype)
        u = (idx - c)[None, :].expand(s, s)
        y = -(idx - c)[:, None].expand(s, s)
        total = w.sum((-1, -2))
        return torch.stack(((w * u).sum((-1, -2)) / total, (w * y).sum((-1, -2)) / total), dim=-1)


class Scale(nn.Module):
    in_rep = out_rep = RepAction(irrep(SO2(), 1))

    def forward(self, v):
        return 2.0 * v


class Pipeline(nn.Module):
    """An eqhand-like model: stage attributes, each declaring its representations."""

    def __init__(self, head):
        super().__init__()
        from escnn import nn as enn

        self.encoder = escnn_c8_stack()
        self.centroid = Centroid()
        self.head = head
        self.tail = Scale()
        self._wrap = lambda x: enn.GeometricTensor(x, self.encoder.in_type)

    def forward(self, x):
        h = self.encoder(self._wrap(x)).tensor
        return self.tail(self.head(self.centroid(h)))


def test_pipeline_of_declared_stages_names_the_broken_stage():
    head = VectorBias()
    head.in_rep = head.out_rep = RepAction(irrep(SO2(), 1))
    r = trace_equivariance(Pipeline(head), _img(), C(8).element(index=2), in_action=ImageRotation(C(8)))
    order = [l.module for l in r.layers]
    assert order.index("encoder") < order.index("centroid") < order.index("head") < order.index("tail")
    assert r.layer("encoder").status == "passed" and r.layer("centroid").status == "passed"
    assert r.first_failure == "head"
    assert r.layer("tail").status == "failed"  # inherits the error ...
    assert r.layer("tail").local_status == "passed"  # ... but is fine on its own
    assert "(model)" in r.skipped  # the root declares nothing


def test_healthy_pipeline_passes_and_round_trips_json():
    r = trace_equivariance(Pipeline(Scale()), _img(), C(8).element(index=4), in_action=ImageRotation(C(8)))
    assert r.first_failure is None
    back = TraceResult.from_json(r.to_json())
    assert back == r


def test_a_module_that_raises_on_the_rotated_input_is_blamed():
    class RaisesOnSecondCall(nn.Module):
        in_rep = out_rep = RepAction(irrep(SO2(), 1))

        def __init__(self):
            super().__init__()
            self.calls = 0

        def forward(self, v):
            self.calls += 1
            if self.calls == 2:
                raise RuntimeError("bad input")
            return v

    r = trace_equivariance(Pipeline(RaisesOnSecondCall()), _img(), C(8).element(index=2),
                           in_action=ImageRotation(C(8)), local=False)
    assert r.first_failure == "head"
    assert r.layer("head").status == "error" and "bad input" in r.layer("head").reason


def test_trace_needs_an_input_action():
    with pytest.raises(InvalidArgument, match="in_action"):
        trace_equivariance(nn.Identity(), _img(), C(4).element(index=1))
    with pytest.raises(InvalidArgument, match="nn.Module"):
        trace_equivariance(lambda x: x, _img(), C(4).element(index=1), in_action=ImageRotation(C(4)))


def test_an_empty_batch_is_refused_not_blamed():
    seq = torch.nn.Sequential(torch.nn.Identity())
    with pytest.raises(InvalidArgument, match="no entries"):
        trace_equivariance(seq, torch.rand(0, 1, 9, 9), C(4).element(index=1), in_action=ImageRotation(C(4)))


class _Mul(nn.Module):
    def __init__(self, w):
        super().__init__()
        self.register_buffer("w", torch.as_tensor(w, dtype=torch.float32))

    def forward(self, v):
        return v * self.w


def test_plain_torch_layers_declared_with_declare_are_blamed():
    import eqcheck

    good, bad = _Mul(2.0), _Mul([1.0, 1.5, 1.0])  # a scalar commutes with rotations; an anisotropy does not
    model = nn.Sequential(eqcheck.declare(good, "SO(3): vector", "SO(3): vector"),
                          eqcheck.declare(bad, "SO(3): vector", "SO(3): vector"), nn.Identity())
    eqcheck.declare(model, "SO(3): vector", "SO(3): vector")
    check = eqcheck.check_equivariance(model, record=False)  # the input drawn from the declaration
    assert check.status == "failed" and check.blame == "ready"
    assert "run trace_equivariance(model, x, g=<" in eqcheck.format_result(check)
    r = trace_equivariance(model, g=None)  # g: the worst element of a default check
    assert r.status == "failed" and r.first_failure == "1" and r.layer("0").status == "passed"
    assert r.layer("1").local_status == "failed" and r.skipped == ["2"]
    text = eqcheck.format_result(r)
    assert "FAILED" in text and "first failure: 1 is the first to break" in text


def test_nothing_declared_says_so_and_how_to_declare():
    import eqcheck

    model = nn.Sequential(_Mul([1.0, 1.5, 1.0]))
    r = trace_equivariance(model, torch.randn(2, 3), eqcheck.SO3().sample(1, generator=0)[0], in_action="SO(3): vector")
    assert r.status == "untested" and not r.layers and r.first_failure is None
    assert "eqcheck.declare(layer, in_rep, out_rep)" in r.reason and "out_action=" in r.reason
    assert "UNTESTED" in eqcheck.format_result(r)
    # out_action= declares the model's own output: now it is compared
    g = eqcheck.SO3().sample(1, generator=0)[0]
    r2 = trace_equivariance(model, torch.randn(2, 3), g, in_action="SO(3): vector", out_action="SO(3): vector")
    assert r2.status == "failed" and r2.first_failure == "(model)" and r2.layer("(model)").kind == "given"
    # and a check of that model hints how to make it traceable, not to trace it
    c = eqcheck.check_equivariance(model, torch.randn(2, 3), "SO(3): vector", "SO(3): vector", record=False)
    assert c.blame == "undeclared" and "declare the model's layers with eqcheck.declare" in eqcheck.format_result(c)
    assert TraceResult.from_json(r2.to_json()) == r2


def test_e3nn_models_are_blamed_down_to_their_layers():
    pytest.importorskip("e3nn")
    import eqcheck
    from e3nn import o3

    class Block(nn.Module):
        def __init__(self, break_it):
            super().__init__()
            self.irreps_in, self.irreps_out = o3.Irreps("2x0e + 1x1o"), o3.Irreps("1x0e + 1x1o")
            self.lin = o3.Linear(self.irreps_in, "1x0e + 2x1o")
            self.tp = o3.FullyConnectedTensorProduct("1x0e + 2x1o", "1x0e + 2x1o", self.irreps_out)
            self.break_it = break_it

        def forward(self, x):
            y = self.lin(x)
            if self.break_it:  # not a layer: breaks rotations between lin and tp
                y = y * torch.tensor([1.0, 1.5, 1.0, 1.0, 1.0, 1.0, 1.0])
            return self.tp(y, y)  # two arguments: traced as m(x1, x2)

    torch.manual_seed(0)
    assert trace_equivariance(Block(False).eval(), g=eqcheck.O3().inversion()).status == "passed"
    r = trace_equivariance(Block(True).eval(), g=eqcheck.O3().sample(1, generator=1)[0])
    assert r.status == "failed" and r.first_failure == "tp"
    assert r.layer("lin").status == "passed" and r.layer("tp").kind == "e3nn"
    assert r.layer("tp").local_status == "passed"  # tp alone is fine: its input was broken before it
    assert "already broken by code that is not a declared layer" in eqcheck.format_result(r)
