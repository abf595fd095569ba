"""Mutants as global forward hooks: what they hit (class, path, copies), what they skip, and
that an eqcheck check sees them (the negative control of every mutant-testing claim)."""

from __future__ import annotations

import copy
import math

import pytest
import torch

import eqcheck
from eqcheck import SO2, RepAction, irrep
from eqcheck.mutants import installed, mutant_from_id, mutants_for, parse_target, read_signature


class Rotator(torch.nn.Module):
    """``v -> 2 v``: SO(2)-equivariant on ``(B, n, 2)`` vectors; declares ``out_rep``."""

    def __init__(self, n: int = 3):
        super().__init__()
        self.n = n
        self.out_rep = n * irrep(SO2(), 1)

    def forward(self, v):
        return 2 * v


class Outer(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.inner = Rotator()

    def forward(self, v):
        return self.inner(v) + 0.0


ACT = RepAction(3 * irrep(SO2(), 1), shape=(3, 2))


def _check(f):
    v = torch.randn(2, 3, 2, generator=torch.Generator().manual_seed(0))
    return eqcheck.check_equivariance(f, v, ACT, ACT, n_samples=4, seed=0, record=False)


def test_signature_and_applicable_mutants_come_from_the_declarations():
    sig = read_signature(Rotator())
    assert (sig.out_kind, sig.group) == ("vectors", "SO(2)")
    names = [m.kind.name for m in mutants_for(Rotator(), "Rotator")]
    assert "vector-freq9" in names and "fibre-pair-swap" not in names
    assert mutants_for(torch.nn.ReLU(), "ReLU") == []  # nothing declared: nothing applies


def test_the_check_passes_unmutated_and_fails_with_the_mutant():
    model = Rotator()
    assert _check(model).status == "passed"
    with installed("Rotator/vector-bias") as h:
        r = _check(model)
    assert r.status == "failed", eqcheck.format_result(r)
    assert h.stats["mutated"] > 0
    assert _check(model).status == "passed"  # removed on exit


def test_copies_and_float64_copies_are_hit_once_per_call():
    model = Rotator()
    with installed("Rotator/vector-reflect") as h:
        out = copy.deepcopy(model).double()(torch.tensor([[[1.0, 2.0]] * 3], dtype=torch.float64))
    torch.testing.assert_close(out, torch.tensor([[[2.0, -4.0]] * 3], dtype=torch.float64))
    assert h.stats["mutated"] == 1


def test_a_path_target_hits_the_submodule_inside_that_class_only():
    outer, alone = Outer(), Rotator()
    v = torch.ones(1, 3, 2)
    with installed("Outer:inner/vector-reflect") as h:
        assert float(outer(v)[0, 0, 1]) == pytest.approx(-2.0)
        assert float(alone(v)[0, 0, 1]) == 2.0  # the same class outside Outer is left alone
    assert h.stats["mutated"] == 1


def test_a_kind_that_does_not_apply_is_skipped_and_counted():
    with installed("Rotator/fibre-pair-swap") as h:
        out = Rotator()(torch.ones(1, 3, 2))
    assert torch.equal(out, 2 * torch.ones(1, 3, 2))  # exact by construction: small integers, doubled
    assert h.stats["mutated"] == 0 and any("does not apply" in k for k in h.stats)


def test_escnn_encoder_mutant_is_c4_exact_and_wrong_at_45_degrees():
    """The pair swap on a C8 regular field: the quarter turns still pass, 45 degrees fails."""
    from escnn import gspaces, nn as enn

    from eqcheck import FieldTypeAction

    gs = gspaces.rot2dOnR2(8)
    tin, tout = enn.FieldType(gs, [gs.regular_repr]), enn.FieldType(gs, [gs.regular_repr])
    layer = enn.PointwiseNonLinearity(tin, "p_relu")  # pixel-wise: exact at every C8 element
    act_in, act_out = FieldTypeAction(tin), FieldTypeAction(tout)
    z = torch.randn(1, 8, 1, 1, generator=torch.Generator().manual_seed(0))  # one pixel: no interpolation
    assert eqcheck.check_equivariance(layer, z, act_in, act_out, record=False).status == "passed"
    with installed("PointwiseNonLinearity/fibre-pair-swap"):
        r = eqcheck.check_equivariance(layer, z, act_in, act_out, record=False)
    status = {round(math.degrees(e.radians)) % 360: e.status for e in r.elements}
    assert {d for d, s in status.items() if s == "passed"} == {0, 90, 180, 270}, eqcheck.format_result(r)
    assert {d for d, s in status.items() if s == "failed"} == {45, 135, 225, 315}, eqcheck.format_result(r)


@pytest.mark.parametrize("bad", ["", "a:b:c", "Enc/der", "Enc der"])
def test_bad_targets_say_the_format(bad):
    with pytest.raises(ValueError, match="Class"):
        parse_target(bad)


def test_bad_ids_say_the_format():
    with pytest.raises(ValueError, match="<target>/<kind>"):
        mutant_from_id("Encoder")
    with pytest.raises(ValueError, match="unknown mutant kind"):
        mutant_from_id("Encoder/nope")


def test_nested_sums_are_read_whatever_their_form():
    """``n * (V + Scalar)`` (x, y rotate, z invariant) as an eqcheck Representation and as an emlp
    rep: points with an invariant z either way, so ``scalar-from-x`` applies and nothing else breaks."""
    from emlp.groups import SO
    from emlp.reps import Scalar, V

    from eqcheck import trivial

    class Points(torch.nn.Module):
        def __init__(self, rep):
            super().__init__()
            self.out_rep = rep

    for rep in (2 * (irrep(SO2(), 1) + trivial(SO2())), (2 * (V + Scalar))(SO(2))):
        sig = read_signature(Points(rep))
        assert (sig.out_kind, sig.group) == ("points_z", "SO(2)"), rep
        assert "scalar-from-x" in [m.kind.name for m in mutants_for(Points(rep), "Points")]
