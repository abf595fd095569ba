"""CameraFrame: v_cam = s * v_math @ P with P = diag(1, -1, -1), and the law P Rz(theta) P = Rz(-theta)."""

from __future__ import annotations

import pytest
import torch

from eqcheck.actions import PointsRotation, RepAction
from eqcheck.groups import C, SO3
from eqhand.stages.frame import P, CameraFrame


def test_maps_math_to_camera_axes_and_scales():
    f = CameraFrame(num_points=2, scale=100.0)
    v = torch.tensor([[[1.0, 2.0, 3.0], [-0.5, 0.25, 0.0]]])
    # exact by construction: small dyadic values times 100 and sign flips
    assert torch.equal(f(v), torch.tensor([[[100.0, -200.0, -300.0], [-50.0, -25.0, 0.0]]]))
    # exact by construction: P is a signed permutation (products of 0 and +-1; its LU divides by +-1)
    assert torch.equal(P @ P, torch.eye(3, dtype=torch.float64)) and torch.det(P) == 1


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_c8_in_math_frame_is_rz_minus_theta_in_camera_frame(dtype):
    # The canonical embedding in the math frame, the renderer's law in the camera frame.
    f = CameraFrame(num_points=5, scale=3.0)
    math_frame, camera = PointsRotation(C(8)), PointsRotation(C(8), frame="camera")
    v = torch.randn(2, 5, 3, dtype=dtype)
    for g in C(8).elements():
        assert torch.allclose(f(math_frame(g, v)), camera(g, f(v)), atol=1e-6 if dtype == torch.float32 else 1e-13)


def test_declared_representations_hold_for_random_so3():
    f = CameraFrame(num_points=4)
    rin, rout = RepAction(f.in_rep, shape=(4, 3)), RepAction(f.out_rep, shape=(4, 3))
    v = torch.randn(3, 4, 3, dtype=torch.float64)
    for g in SO3().sample(5, generator=torch.Generator().manual_seed(0)):
        assert torch.allclose(f(rin(g, v)), rout(g, f(v)), atol=1e-12)


def test_negative_control_without_the_flip_fails_the_camera_law():
    identity = CameraFrame(num_points=1)
    identity.signs = torch.ones(3)
    g = C(8).element(index=2)
    v = torch.tensor([[[1.0, 0.0, 0.0]]])
    camera, math_frame = PointsRotation(C(8), frame="camera"), PointsRotation(C(8))
    assert (identity(math_frame(g, v)) - camera(g, identity(v))).abs().max() > 1.0


def test_bad_input_and_arguments():
    f = CameraFrame(num_points=954)
    with pytest.raises(ValueError, match=r"expected points \(\.\.\., 954, 3\)"):
        f(torch.zeros(2, 954, 2))
    with pytest.raises(ValueError, match="scale"):
        CameraFrame(scale=0)
    with pytest.raises(ValueError, match="num_points"):
        CameraFrame(num_points=0)
