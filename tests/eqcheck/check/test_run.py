"""Never a vacuous pass (issue 18): degenerate elements and inputs are no evidence, the check covers
the group it claims, and the model runs on a copy of its input.

The eight rows of issue 18's table, each with the correct model on a generic input as its control
(which must pass) and the broken model on a generic input (which must still fail)."""

from __future__ import annotations

import pytest
import torch

from eqcheck import (
    C,
    ImageRotation,
    NodePermutation,
    O3,
    RepAction,
    S,
    SO3,
    assert_equivariant,
    check_equivariance,
    format_result,
)
from eqcheck.check.plan import DEGENERATE_REASON, IN_PLACE_REASON

pytestmark = pytest.mark.eqcheck_no_record

ROT = ImageRotation(C(4))
IDENTITY_ONLY = DEGENERATE_REASON.format(which="the identity only")
INVARIANT = DEGENERATE_REASON.format(which="an invariant input")


def _conv(padding=0, mode="zeros", symmetric=False, seed=0):
    """A 5x5 conv with a random kernel (broken: not rotation-equivariant) or that kernel averaged
    over the quarter turns (correct: C4-equivariant by construction)."""
    torch.manual_seed(seed)
    conv = torch.nn.Conv2d(1, 1, 5, padding=padding, padding_mode=mode, bias=False).double()
    if symmetric:
        with torch.no_grad():
            k = conv.weight[0, 0]
            conv.weight[0, 0] = sum(torch.rot90(k, j, (0, 1)) for j in range(4)) / 4
    return conv.eval()


def _generic():
    return torch.rand(2, 1, 17, 17, generator=torch.Generator().manual_seed(1), dtype=torch.float64)


CONSTANT = torch.ones(2, 1, 17, 17, dtype=torch.float64)


def _controls(broken, correct, x, in_action, out_action, **kw):
    """The controls of a row: on a generic input the correct model passes, the broken one fails."""
    good = check_equivariance(correct, x, in_action, out_action, **kw)
    bad = check_equivariance(broken, x, in_action, out_action, **kw)
    assert good.status == "passed" and good.informative > 0, format_result(good)
    assert bad.status == "failed", format_result(bad)


# ------------------------------------------------------------------------------ the eight rows
def test_row1_the_identity_only_is_untested():
    r = check_equivariance(_conv(2), _generic(), ROT, ROT, elements=[0])
    assert r.status == "untested" and r.reason.startswith(IDENTITY_ONLY), r.reason
    assert r.informative == 0 and r.elements[0].degenerate and r.elements[0].moved <= 1e-12
    _controls(_conv(2), _conv(2, symmetric=True), _generic(), ROT, ROT)


def test_row2_a_repeated_identity_is_untested():
    r = check_equivariance(_conv(2), _generic(), ROT, ROT, elements=[0, 0, 0])
    assert r.status == "untested" and r.reason.startswith(IDENTITY_ONLY), r.reason
    assert all(e.degenerate for e in r.elements)
    _controls(_conv(2), _conv(2, symmetric=True), _generic(), ROT, ROT)


def test_row3_assert_equivariant_raises_on_the_identity_only_unless_the_user_opts_in():
    with pytest.raises(AssertionError, match="UNTESTED") as info:
        assert_equivariant(_conv(2), _generic(), ROT, ROT, elements=[0])
    assert "leaves the input unchanged" in str(info.value)
    r = assert_equivariant(_conv(2), _generic(), ROT, ROT, elements=[0], allow_untested=True)
    assert r.status == "untested"
    assert assert_equivariant(_conv(2, symmetric=True), _generic(), ROT, ROT).status == "passed"  # control
    with pytest.raises(AssertionError, match="FAILED"):
        assert_equivariant(_conv(2), _generic(), ROT, ROT, diagnose=False)


def test_row4_a_circular_conv_on_a_constant_image_is_untested():
    broken = _conv(2, "circular")
    r = check_equivariance(broken, CONSTANT, ROT, ROT)
    assert r.status == "untested" and r.reason.startswith(INVARIANT), r.reason
    assert len(r.elements) == 4 and all(e.degenerate and e.passed for e in r.elements)
    _controls(broken, _conv(2, "circular", symmetric=True), _generic(), ROT, ROT)


def test_row5_an_unpadded_conv_on_a_constant_image_is_untested():
    r = check_equivariance(_conv(0), CONSTANT, ROT, ROT)
    assert r.status == "untested" and r.reason.startswith(INVARIANT), r.reason
    _controls(_conv(0), _conv(0, symmetric=True), _generic(), ROT, ROT)


def test_row6_nodes_that_are_all_equal_are_an_invariant_input():
    P = NodePermutation(S(6))

    def special(x):  # node 0 is special: not permutation-equivariant
        return x * x[:, :1]

    def correct(x):
        return x * x.mean(1, keepdim=True)

    equal = torch.ones(2, 6, 3, dtype=torch.float64)
    r = check_equivariance(special, equal, P, P)
    assert r.status == "untested" and r.reason.startswith(INVARIANT), r.reason
    generic = torch.randn(2, 6, 3, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    _controls(special, correct, generic, P, P)


def _cross(v):  # two vectors -> their cross product: a pseudo-vector (1e), odd only under the inversion
    return torch.linalg.cross(v[..., :3], v[..., 3:])


def _vectors():
    return torch.randn(4, 6, generator=torch.Generator().manual_seed(3), dtype=torch.float64)


def test_row7_o3_samples_meet_the_inversion_coset_so_a_wrong_parity_fails():
    els = O3().sample(2, generator=0)
    assert sorted(g.parity for g in els) == [-1, 1]  # half of every sample is improper
    r = check_equivariance(_cross, _vectors(), RepAction("O(3): 2x1o"), RepAction("O(3): 1x1o"), elements=els)
    assert r.status == "failed", format_result(r)
    assert [e.status for g, e in zip(r.group_elements, r.elements) if g.parity < 0] == ["failed"]
    good = check_equivariance(_cross, _vectors(), RepAction("O(3): 2x1o"), RepAction("O(3): 1x1e"), elements=els)
    assert good.status == "passed" and good.informative == 2, format_result(good)  # control: declared 1e


def test_row8_so3_in_and_o3_out_is_refused_not_narrowed():
    r = check_equivariance(_cross, _vectors(), RepAction("SO(3): 2x1o"), RepAction("O(3): 1x1o"))
    assert r.status == "untested", format_result(r)
    assert "SO(3)" in r.reason and "O(3)" in r.reason and "never narrowed silently" in r.reason
    # declared on one group, the larger one is checked: the wrong parity fails, the right one passes
    bad = check_equivariance(_cross, _vectors(), RepAction("O(3): 2x1o"), RepAction("O(3): 1x1o"))
    good = check_equivariance(_cross, _vectors(), RepAction("O(3): 2x1o"), RepAction("O(3): 1x1e"))
    assert bad.status == "failed" and good.status == "passed", (format_result(bad), format_result(good))
    assert good.coverage["group"] == "O(3)" and all(k["covered"] for k in good.coverage["generators"])
    # checking SO(3) on purpose (its elements given) is the caller's choice, and says so
    on_purpose = check_equivariance(_cross, _vectors(), RepAction("SO(3): 2x1o"), RepAction("O(3): 1x1o"),
                                    elements=SO3().special_elements()[1:5])
    assert on_purpose.status == "passed" and on_purpose.coverage["elements"] == "4 given elements"


# ------------------------------------------------------------------------------ the mechanics
def test_a_failing_degenerate_element_still_fails():
    def not_deterministic(x, state={"n": 0}):
        state["n"] += 1
        return x + state["n"]

    r = check_equivariance(not_deterministic, _generic(), ROT, ROT, elements=[0])
    assert r.status == "failed" and r.elements[0].degenerate


def test_partially_invariant_input_is_judged_element_by_element():
    """A C4-symmetric image under C8: the quarter turns leave it unchanged (degenerate), the odd
    multiples of 45 degrees move it (informative)."""
    from eqcheck.inputs import BandLimitedField

    img = BandLimitedField(1, 2.0, seed=0).render(None, 17)
    sym = sum(torch.rot90(img, k, (-2, -1)) for k in range(4)) / 4
    rot8 = ImageRotation(C(8))
    r = check_equivariance(lambda x: x ** 2, sym, rot8, rot8)
    assert r.status == "passed", format_result(r)
    degenerate = {e.label for e in r.elements if e.degenerate}
    assert degenerate == {g.label for g in C(8).elements() if g.index % 2 == 0}
    assert r.informative == 4


def test_format_result_and_json_say_which_elements_were_evidence():
    r = check_equivariance(_conv(2, symmetric=True), _generic(), ROT, ROT)
    text = format_result(r)
    assert "evidence: 3 informative element(s) of 4; 1 degenerate" in text
    assert "coverage: group C4 checked (all 4 elements of C4); covered: C4[1] (90°) yes" in text
    assert "DEGENERATE: moves x by 0, no evidence" in text
    d = r.to_json()
    assert d["informative"] == 3 and d["degenerate"] == 1 and d["exact"]["informative"] == 3
    assert [e["degenerate"] for e in d["elements"]] == [True, False, False, False]
    assert d["coverage"]["generators"] == [{"label": "C4[1] (90°)", "covered": True}]
    back = type(r).from_json(d)
    assert back.informative == 3 and back.coverage == d["coverage"] and back.elements[0].degenerate


def test_elements_that_generate_a_subgroup_leave_a_generator_uncovered():
    rot8 = ImageRotation(C(8))
    r = check_equivariance(lambda x: x ** 2, _generic(), rot8, rot8, elements=[2, 4])
    assert r.status == "passed"
    assert r.coverage["generators"] == [{"label": "C8[1] (45°)", "covered": False}] and r.coverage["generated"] == 4


def test_a_model_that_writes_into_its_input_is_an_error_and_the_users_tensor_is_untouched():
    def scales_in_place(x):
        x.mul_(2)
        return x

    x = _generic()
    before = x.clone()
    r = check_equivariance(scales_in_place, x, ROT, ROT)
    assert r.status == "error" and r.reason == IN_PLACE_REASON
    assert r.reason.startswith("the model changed its input in place")
    assert torch.equal(x, before)  # exact by construction: the user's tensor was never handed over
    assert check_equivariance(lambda t: 2 * t, x, ROT, ROT).status == "passed"  # control: out of place
