"""Declarations read from a model, given as text or as tuples, and declared with eqcheck.declare."""

import copy

import pytest
import torch

import eqcheck
from eqcheck.actions import Pair, RepAction, Trivial
from eqcheck.check.declarations import (
    HOW_TO_DECLARE,
    as_action,
    blame_readiness,
    declare,
    infer_declarations,
    module_declarations,
)
from eqcheck.errors import InvalidArgument
from eqcheck.groups import O3, SO3


class Scale(torch.nn.Module):
    def forward(self, v):
        return 2.0 * v


def test_text_is_an_action_anywhere_one_is_expected():
    assert as_action("O(3): 4x0e + 2x1o").dim == 10
    assert as_action("4x0e + 2x1o").rep.group == O3()  # a bare e3nn string is of O(3)
    pair = as_action(("1x1o", "SO(3): vector"))
    assert isinstance(pair, Pair) and [a.dim for a in pair.actions] == [3, 3]
    r = eqcheck.check_equivariance(Scale(), torch.randn(4, 10), "O(3): 4x0e + 2x1o", "O(3): 4x0e + 2x1o", record=False)
    assert r.passed and any(g.parity < 0 for g in r.group_elements)
    bad = eqcheck.check_equivariance(Scale(), torch.randn(4, 3), "O(3): 1o", "O(3): 1e", record=False)
    assert bad.status == "failed" and all("inversion" in e.label for e in bad.elements if e.status == "failed")
    with pytest.raises(InvalidArgument, match="cannot read the representation 'O\\(3\\): 1q'.*bare e3nn"):
        as_action("O(3): 1q")


def test_declare_is_read_first_and_survives_copies_and_casts():
    m = declare(Scale(), "SO(3): vector", "SO(3): vector")
    assert module_declarations(m).source == "declare"
    assert module_declarations(copy.deepcopy(m).double()).in_rep == "SO(3): vector"
    r = eqcheck.check_equivariance(m, record=False)  # declared, and the input drawn from it
    assert r.passed and r.group == "SO(3)"
    m.in_rep, m.out_rep = "SO(3): 2*vector", "SO(3): 2*vector"  # attributes come after declare
    assert module_declarations(m).in_rep == "SO(3): vector"
    with pytest.raises(InvalidArgument, match="out_rep is missing"):
        declare(Scale(), "SO(3): vector")
    with pytest.raises(InvalidArgument, match="cannot read"):
        declare(Scale(), "SO(3): vector", "SO(3): nonsense")


def test_an_undeclared_model_is_told_every_way_to_declare():
    with pytest.raises(InvalidArgument) as e:
        infer_declarations(torch.nn.Linear(3, 3))
    for way in ("in_action=", "eqcheck.declare(model, in_rep, out_rep)", "in_type", "in_rep", "irreps_in",
                "irreps_in1", "rep_in"):
        assert way in str(e.value), way
    assert HOW_TO_DECLARE in str(e.value)


def test_attribute_declarations_of_plain_modules():
    m = Scale()
    m.irreps_in, m.irreps_out = "1x1o", "1x1o"  # e3nn-style strings on a plain module
    d = module_declarations(m)
    assert d.source == "e3nn" and as_action(d.in_rep).dim == 3
    m2 = Scale()
    m2.in_rep, m2.out_rep = RepAction("SO(3): vector"), Trivial(SO3())
    assert module_declarations(m2).source == "attributes"
    assert module_declarations(lambda v: v) is None


def test_blame_readiness():
    seq = torch.nn.Sequential(Scale(), Scale())
    assert blame_readiness(seq) == "undeclared"
    declare(seq[0], "SO(3): vector", "SO(3): vector")
    assert blame_readiness(seq) == "ready"
    assert blame_readiness(Scale()) == "leaf" and blame_readiness(lambda v: v) == "leaf"


def test_text_stands_for_an_action_in_pairs_and_structured_data():
    from eqcheck.actions import Structured

    p = Pair("O(3): 1o", "2x0e")
    assert [a.dim for a in p.actions] == [3, 2] and p.group == O3()
    s = Structured(h="O(3): 1o", e=Trivial(O3()))
    assert s.fields["h"].dim == 3
