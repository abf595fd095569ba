import numpy as np
import pytest

from eqhand.hand import HandPose, HandShape, articulate, forward_kinematics, rest_skeleton
from eqhand.hand.kinematics import DOF_LIMITS_DEG, DOF_NAMES, N_DOF, clip_to_limits
from eqhand.hand.skeleton import finger_chain
from eqhand.hand.template import template


def test_at_least_20_dof_with_limits():
    assert N_DOF >= 20 and len(DOF_NAMES) == N_DOF
    assert DOF_LIMITS_DEG.shape == (N_DOF, 2)
    assert np.all(DOF_LIMITS_DEG[:, 0] < DOF_LIMITS_DEG[:, 1])
    for name in ("thumb_cmc_flex", "thumb_cmc_abd", "thumb_mcp_flex", "thumb_ip_flex", "index_mcp_flex",
                 "index_mcp_spread", "index_pip_flex", "little_dip_flex"):
        assert name in DOF_NAMES


def test_rest_pose_has_human_proportions():
    j = rest_skeleton().joints
    assert np.allclose(j[0], 0.0)  # wrist at the origin
    length = np.linalg.norm(j[finger_chain("middle")[3]] - j[0])
    assert 170.0 < length < 190.0  # ~180 mm hand
    assert j[finger_chain("thumb")[3], 0] > 0  # thumb on +x
    assert all(j[finger_chain(f)[3], 1] < -120 for f in ("index", "middle", "ring"))  # fingers along -y
    big = rest_skeleton(HandShape(length_mm=198.0)).joints
    assert np.allclose(big, j * 198.0 / 180.0)


def test_zero_pose_is_rest_and_flexion_curls_toward_the_palm():
    sk = rest_skeleton()
    joints, skin = forward_kinematics(np.zeros(N_DOF), sk)
    assert np.allclose(joints, sk.joints)
    assert np.allclose(skin, np.eye(4))
    a = np.zeros(N_DOF)
    a[DOF_NAMES.index("index_pip_flex")] = np.radians(90)
    bent, _ = forward_kinematics(a, sk)
    tip, pip = finger_chain("index")[3], finger_chain("index")[1]
    assert bent[tip, 2] < sk.joints[tip, 2] - 20  # toward the palmar side (-z)
    # bone lengths are preserved
    assert np.isclose(np.linalg.norm(bent[tip] - bent[pip]), np.linalg.norm(sk.joints[tip] - sk.joints[pip]))
    assert np.allclose(bent[:tip - 2], sk.joints[:tip - 2])  # joints before the PIP do not move


def test_spread_moves_fingers_apart():
    sk = rest_skeleton()
    a = np.zeros(N_DOF)
    for f in ("index", "little"):
        a[DOF_NAMES.index(f"{f}_mcp_spread")] = np.radians(15)
    j, _ = forward_kinematics(a, sk)
    assert j[8, 0] > sk.joints[8, 0] + 5  # index tip toward +x (away from the middle)
    assert j[20, 0] < sk.joints[20, 0] - 5  # little tip toward -x


def test_clip_and_errors():
    big = np.full(N_DOF, 10.0)
    c = clip_to_limits(big)
    assert np.allclose(c, np.radians(DOF_LIMITS_DEG[:, 1]))
    with pytest.raises(ValueError, match=r"shape \(21,\)"):
        clip_to_limits(np.zeros(20))
    with pytest.raises(ValueError, match="NaN"):
        clip_to_limits(np.full(N_DOF, np.nan))
    with pytest.raises(ValueError, match="length_mm"):
        HandShape(length_mm=50.0)


def test_skinning_follows_a_global_rigid_motion():
    # LBS weights sum to one, so a rigid motion of the whole hand moves the skinned mesh rigidly
    pose = HandPose.named("pinch")
    v, j = articulate(pose)
    t = template()
    assert np.allclose(t.weights.sum(axis=1), 1.0) and t.weights.min() >= 0
    from eqhand.hand.skinning import linear_blend_skinning

    sk = rest_skeleton()
    _, skin = forward_kinematics(pose.angles, sk)
    m = np.eye(4)
    c, s = np.cos(0.7), np.sin(0.7)
    m[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    m[:3, 3] = [10.0, -5.0, 300.0]
    moved = linear_blend_skinning(t.rest_vertices(skeleton=sk), t.weights, m @ skin)
    assert np.allclose(moved, v @ m[:3, :3].T + m[:3, 3])
