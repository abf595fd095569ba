"""PointsRotation: rows rotated by x @ R.T; planar elements by Rz(theta), camera frame Rz(-theta)."""

import doctest
import math

import pytest
import torch
from hypothesis import given

import eqcheck.actions.points as points_module
from eqcheck.actions import ImageRotation, PointsRotation
from eqcheck.actions.points import CAMERA_FROM_MATH
from eqcheck.errors import InvalidArgument, ShapeMismatch
from eqcheck.groups import SO2, SO3, C
from eqcheck.strategies import elements, point_clouds


def Rz(a):
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)


def test_doctest():
    assert doctest.testmod(points_module).failed == 0


@given(elements(SO3()), point_clouds(n=[1, 7], batch_size=[None, 2], dtype=torch.float64))
def test_rows_are_rotated(g, x):
    y = PointsRotation(SO3())(g, x)
    assert torch.allclose(y, (g.matrix @ x.transpose(-1, -2)).transpose(-1, -2), atol=1e-12)
    assert torch.allclose(y.norm(dim=-1), x.norm(dim=-1), atol=1e-12)


@given(elements(C(8)), elements(SO2()))
def test_planar_elements_use_rz_and_camera_frame_uses_rz_minus_theta(g, h):
    for e in (g, h):
        group = e.group
        assert torch.allclose(PointsRotation(group).rotation(e), Rz(e.radians), atol=1e-12)
        assert torch.allclose(PointsRotation(group, frame="camera").rotation(e), Rz(-e.radians), atol=1e-12)


@given(elements(SO3()), elements(SO3()))
def test_camera_frame_is_an_action(a, b):
    act = PointsRotation(SO3(), frame="camera")
    x = torch.randn(4, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    assert torch.allclose(act(a, act(b, x)), act(a * b, x), atol=1e-12)
    assert torch.allclose(act.rotation(a), CAMERA_FROM_MATH @ a.matrix @ CAMERA_FROM_MATH, atol=1e-15)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_camera_frame_law_matches_image_rotation_through_a_pinhole(k):
    """Project a point with a pinhole (fx = fy, principal point at the centre) into a one-pixel
    image: rotating the point by the camera-frame action moves its pixel exactly as the
    counter-clockwise image rotation moves the image (docs/CONVENTIONS.md). The math-frame
    action (Rz(+theta)) moves it the other way: a negative control."""
    S, f = 9, 100.0
    c = (S - 1) / 2

    def render(p):
        u, v = f * p[0] / p[2] + c, f * p[1] / p[2] + c  # u column (right), v row (down)
        img = torch.zeros(1, 1, S, S)
        img[0, 0, round(v.item()), round(u.item())] = 1.0
        return img

    p = torch.tensor([3.0 * 5 / f * 1, -2.0 * 5 / f, 5.0], dtype=torch.float64)  # 3 px right, 2 px up
    g = C(4).element(index=k)
    rotated_image = ImageRotation(C(4))(g, render(p))
    # exact by construction: both sides are one-hot images at rounded pixel positions
    assert torch.equal(render(PointsRotation(C(4), frame="camera")(g, p[None])[0]), rotated_image)
    if k != 2:
        assert not torch.equal(render(PointsRotation(C(4))(g, p[None])[0]), rotated_image)


def test_dtype_and_validation():
    act = PointsRotation(C(8))
    x = torch.randn(2, 5, 3)
    y = act(C(8).element(index=1), x)
    assert y.dtype == torch.float32 and y.shape == x.shape and act.always_exact
    assert act.is_exact(C(8).element(index=1))
    with pytest.raises(ShapeMismatch, match=r"expected points as rows, shape \(\.\.\., n, 3\), got shape \(5, 2\)"):
        act(C(8).identity(), torch.zeros(5, 2))
    with pytest.raises(InvalidArgument, match="frame must be one of"):
        PointsRotation(SO3(), frame="world")
    with pytest.raises(InvalidArgument, match="floating-point"):
        act(C(8).identity(), torch.zeros(5, 3, dtype=torch.int32))
    with pytest.raises(InvalidArgument, match="does not embed into C8"):
        act(SO3().element(degrees=45, axis=(1, 0, 0)), x)
