import pytest

from eqhand.hand.skeleton import BONES, FINGERS, JOINT_NAMES, N_JOINTS, PARENTS, TIPS, finger_chain, joint_index


def test_21_joints_in_ge_et_al_order():
    # wrist, then thumb (CMC = Ge et al.'s "thumb MCP"), index, middle, ring, little; base to tip
    assert N_JOINTS == 21
    assert JOINT_NAMES[0] == "wrist"
    assert JOINT_NAMES[1:5] == ("thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip")
    for f, finger in enumerate(FINGERS[1:], start=1):
        assert JOINT_NAMES[4 * f + 1: 4 * f + 5] == tuple(f"{finger}_{j}" for j in ("mcp", "pip", "dip", "tip"))
    assert FINGERS == ("thumb", "index", "middle", "ring", "little")


def test_parents_form_five_chains_from_the_wrist():
    assert PARENTS[0] == -1
    for j in range(1, N_JOINTS):
        assert 0 <= PARENTS[j] < j
    assert [PARENTS[c[0]] for c in map(finger_chain, FINGERS)] == [0] * 5
    assert TIPS == (4, 8, 12, 16, 20)
    assert len(BONES) == 20


def test_lookup_errors_name_the_valid_choices():
    assert joint_index("ring_dip") == 15
    with pytest.raises(ValueError, match="wrist"):
        joint_index("ring_knuckle")
    with pytest.raises(ValueError, match="thumb"):
        finger_chain("pinky")
    with pytest.raises(ValueError, match="0..4"):
        finger_chain(5)
