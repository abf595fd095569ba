import numpy as np
import pytest

from eqhand.hand import HandPose, HandShape, sample_orientation, sample_pose, sample_shape
from eqhand.hand.kinematics import DOF_LIMITS_DEG
from eqhand.hand.pose import PROTOTYPES_DEG, prototype


def test_prototypes_cover_open_fist_pinch_pointing():
    for name in ("open", "fist", "pinch", "pointing"):
        assert name in PROTOTYPES_DEG
        assert prototype(name).shape == (21,)
    with pytest.raises(ValueError, match="open"):
        prototype("wave")
    fist, open_ = prototype("fist"), prototype("open")
    assert fist.sum() > open_.sum() + 5  # a fist is much more flexed


def test_samples_are_deterministic_and_within_limits():
    lim = np.radians(DOF_LIMITS_DEG)
    a = [sample_pose(np.random.default_rng(7)).angles for _ in range(2)]
    assert np.array_equal(a[0], a[1])  # exact by construction: the same operations on the same values in one process
    rng = np.random.default_rng(0)
    poses = np.stack([sample_pose(rng).angles for _ in range(200)])
    assert np.all(poses >= lim[:, 0] - 1e-12) and np.all(poses <= lim[:, 1] + 1e-12)
    assert poses.std(axis=0).min() > np.radians(2)  # every DoF varies


def test_orientations_are_rotations_with_both_palm_and_back_views():
    rng = np.random.default_rng(1)
    rs = [sample_orientation(rng) for _ in range(100)]
    for r in rs:
        assert np.allclose(r @ r.T, np.eye(3)) and np.isclose(np.linalg.det(r), 1.0)
    palm_normal_z = np.array([(r @ [0, 0, -1.0])[2] for r in rs])
    assert (palm_normal_z < 0).mean() > 0.3 and (palm_normal_z > 0).mean() > 0.3


def test_shapes_within_documented_ranges():
    rng = np.random.default_rng(2)
    shapes = [sample_shape(rng) for _ in range(200)]
    lengths = np.array([s.length_mm for s in shapes])
    assert lengths.min() >= 160 and lengths.max() <= 200 and 175 < lengths.mean() < 185
    s = shapes[0]
    assert HandShape.from_array(s.as_array()) == s
    with pytest.raises(ValueError, match="5 factors"):
        HandShape(finger_length=(1.0, 1.0))
    with pytest.raises(ValueError, match=r"shape \(21,\)"):
        HandPose(np.zeros(3))
