"""Structured inputs and outputs, one action per field (issue 10, item 3): a small graph-like model
with positions, node features, an invariant energy and equivariant forces."""

from __future__ import annotations

import collections
import dataclasses
import json

import pytest
import torch
from hypothesis import given
from torch import nn

from eqcheck import (
    SO3,
    CheckResult,
    InvalidArgument,
    PointsRotation,
    ShapeMismatch,
    Structured,
    Trivial,
    check_equivariance,
    format_result,
    trace_equivariance,
)
from eqcheck.strategies import elements

# eqcheck's own unit tests: their deliberately broken functions are no claim about the project.
pytestmark = pytest.mark.eqcheck_no_record

G = SO3()
VEC = PointsRotation(G)  # rotations act on positions and on forces alike (no translations here)
INP = Structured(positions=VEC, features=Trivial(G))
OUT = Structured(positions=VEC, features=Trivial(G), energy=Trivial(G), forces=VEC)


@dataclasses.dataclass
class GraphOut:
    positions: torch.Tensor
    features: torch.Tensor
    energy: torch.Tensor
    forces: torch.Tensor
    n_nodes: int = 0  # not a tensor: left alone by the action, compared as a number


Graph = collections.namedtuple("Graph", ["positions", "features"])


class Interaction(nn.Module):
    """Invariant node features updated from squared distances to the centroid (rotation invariant)."""

    in_rep = out_rep = INP

    def forward(self, g):
        p, h = g["positions"], g["features"]
        r2 = ((p - p.mean(1, keepdim=True)) ** 2).sum(-1, keepdim=True)
        return {"positions": p, "features": h * torch.tanh(r2) + r2}


class Readout(nn.Module):
    """Energy = sum of features; forces = -(centred positions) x mean feature (equivariant); ``bias``
    adds a fixed vector to the forces (breaks rotations, forces only)."""

    in_rep = INP
    out_rep = OUT

    def __init__(self, bias: float = 0.0):
        super().__init__()
        self.bias = bias

    def forward(self, g):
        p, h = g["positions"], g["features"]
        c = p - p.mean(1, keepdim=True)
        forces = -c * h.mean(-1, keepdim=True) + self.bias * torch.tensor([1.0, 0.0, 0.0], dtype=p.dtype)
        return GraphOut(p, h, h.sum((1, 2))[:, None], forces, n_nodes=p.shape[1])


class GraphNet(nn.Module):
    in_rep = INP
    out_rep = OUT

    def __init__(self, bias: float = 0.0):
        super().__init__()
        self.interaction = Interaction()
        self.readout = Readout(bias)

    def forward(self, g):
        if isinstance(g, tuple):  # a named tuple input works too
            g = g._asdict()
        return self.readout(self.interaction(g))


def _graph(dtype=torch.float64, b=2, n=7, f=4):
    gen = torch.Generator().manual_seed(0)
    return {"positions": torch.randn(b, n, 3, generator=gen, dtype=dtype),
            "features": torch.rand(b, n, f, generator=gen, dtype=dtype)}


def test_the_action_acts_field_by_field_and_keeps_the_type():
    g = G.sample(1, generator=0)[0]
    out = OUT(g, GraphOut(torch.randn(1, 5, 3), torch.ones(1, 5, 2), torch.ones(1, 1), torch.randn(1, 5, 3), 5))
    assert isinstance(out, GraphOut) and out.n_nodes == 5
    assert torch.equal(out.energy, torch.ones(1, 1))  # exact by construction: the invariant passes through untouched
    nt = INP(g, Graph(torch.randn(1, 5, 3), torch.ones(1, 5, 2)))
    assert isinstance(nt, Graph)
    assert OUT.is_exact(g) and "energy=Trivial(SO(3))" in OUT.name


@given(g=elements(G), h=elements(G))
def test_the_action_laws_hold_field_by_field(g, h):
    """e.x = x and g.(h.x) = (gh).x, on every field (rotations of points are exact matrix products)."""
    x = _graph(b=1, n=4)
    e = OUT.group.identity()
    # exact by construction: the identity moves nothing
    assert all(torch.equal(a, b) for a, b in zip(INP(e, x).values(), x.values()))
    left, right = INP(g, INP(h, x)), INP(G.compose(g, h), x)
    for k in x:
        assert torch.allclose(left[k], right[k], atol=1e-12), k


def test_an_equivariant_graph_model_passes_field_by_field():
    r = check_equivariance(GraphNet(), _graph(), n_samples=4)  # actions read from in_rep / out_rep
    assert r.passed, format_result(r)
    e = r.elements[-1]
    assert set(e.fields) == {"positions", "features", "energy", "forces", "n_nodes"}
    assert all(f.status == "passed" for f in e.fields.values())
    assert max(f.rel_max for f in e.fields.values()) < 1e-12
    # named-tuple input, mapping declaration on the output: the same check
    r2 = check_equivariance(GraphNet(), Graph(**_graph()), INP,
                            {"positions": VEC, "features": Trivial(G), "energy": Trivial(G), "forces": VEC},
                            n_samples=4)
    assert r2.passed and r2.out_action.startswith("Structured(")


def test_a_broken_field_is_named_and_the_others_still_pass():
    r = check_equivariance(GraphNet(bias=1e-3), _graph(), n_samples=4)
    assert r.status == "failed"
    summary = r.field_summary()
    assert summary["forces"]["failed"] > 0
    assert all(summary[k]["failed"] == 0 for k in ("positions", "features", "energy"))
    assert r.worst.worst_field == "forces" and r.worst.fields["forces"].ratio > 100
    text = format_result(r)
    assert "field 'forces'" in text and "fields (each against its own scale" in text
    line = next(l for l in text.splitlines() if l.strip().startswith("forces"))
    assert "not passed" in line
    assert next(l for l in text.splitlines() if l.strip().startswith("energy")).split()[1] == "passed:"


def test_per_field_entries_survive_json():
    r = check_equivariance(GraphNet(bias=1e-3), _graph(), n_samples=2)
    d = json.loads(r.to_json_string())
    assert d["elements"][1]["fields"]["forces"]["status"] in ("passed", "failed")
    assert d["fields"]["forces"]["failed"] >= 1 and d["fields"]["energy"]["failed"] == 0
    assert d["elements"][0]["worst_field"] in d["fields"]
    back = CheckResult.from_json(d)
    assert back.to_json() == d
    plain = check_equivariance(lambda p: 2 * p, torch.randn(3, 3), VEC, VEC, n_samples=1)
    assert plain.to_json()["fields"] is None and plain.elements[0].fields is None  # one tensor: no fields


def test_blame_finds_the_broken_layer_and_its_field():
    g = G.sample(1, generator=3)[0]
    t = trace_equivariance(GraphNet(bias=1e-3), _graph(), g)
    assert t.first_failure == "readout", [(l.module, l.status) for l in t.layers]
    assert t.layer("interaction").status == "passed"
    bad = t.layer("readout")
    assert bad.fields["forces"].status == "failed" and bad.fields["energy"].status == "passed"
    assert bad.local_status == "failed"
    assert t.layer("(model)").status == "failed"


def test_bad_structured_data_is_refused_with_the_fix():
    with pytest.raises(ShapeMismatch, match=r"no field\(s\) \['features'\]"):
        check_equivariance(lambda g: g, {"positions": torch.randn(1, 3, 3)}, INP, INP)
    with pytest.raises(InvalidArgument, match=r"\['charge'\] hold tensors but have no action.*charge=Trivial"):
        check_equivariance(lambda g: g, dict(_graph(), charge=torch.ones(2, 7)), INP, INP)
    with pytest.raises(ShapeMismatch, match="field 'positions'"):
        check_equivariance(lambda g: g, {"positions": torch.randn(1, 3, 2), "features": torch.ones(1, 3, 1)},
                           INP, INP)
    with pytest.raises(InvalidArgument, match="at least one field"):
        Structured()
