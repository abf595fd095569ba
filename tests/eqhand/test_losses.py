"""Eq. 1 and Eq. 2 against hand-computed values, their invariances, and the loss weights."""

import math

import pytest
import torch

from eqhand.losses import (LAMBDA_L, LAMBDA_V, MeshLoss, laplacian_loss, laplacian_matrix,
                           neighbours_from_faces, vertex_loss)

# A square split into two triangles: 0-1-2 and 0-2-3. Neighbours: 0:{1,2,3} 1:{0,2} 2:{0,1,3} 3:{0,2}
FACES = torch.tensor([[0, 1, 2], [0, 2, 3]])
NEIGHBOURS = [[1, 2, 3], [0, 2], [0, 1, 3], [0, 2]]


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)


def test_neighbours_from_faces():
    assert neighbours_from_faces(FACES, 4) == NEIGHBOURS


def test_neighbours_from_faces_rejects_bad_indices():
    with pytest.raises(ValueError, match=r"\[0, 3\)"):
        neighbours_from_faces(FACES, 3)


def test_vertex_loss_hand_computed():
    target = torch.zeros(1, 4, 3)
    pred = torch.tensor([[[1.0, 0, 0], [0, 2, 0], [0, 0, 0], [1, 1, 1]]])
    # squared norms 1, 4, 0, 3 -> mean 2 (Eq. 1 sums xyz, averages vertices)
    assert vertex_loss(pred, target).item() == pytest.approx(2.0)
    # torch's MSELoss also averages over xyz: Eq. 1 / 3
    assert torch.nn.functional.mse_loss(pred, target).item() == pytest.approx(2.0 / 3)


def test_vertex_loss_averages_over_batch():
    t = torch.zeros(2, 4, 3)
    p = torch.zeros(2, 4, 3)
    p[1] = 1.0  # second sample: each vertex squared error 3
    assert vertex_loss(p, t).item() == pytest.approx(1.5)


def test_laplacian_matrix_rows():
    lap = laplacian_matrix(NEIGHBOURS, dtype=torch.float64)
    expected = torch.tensor([
        [1, -1 / 3, -1 / 3, -1 / 3],
        [-1 / 2, 1, -1 / 2, 0],
        [-1 / 3, -1 / 3, 1, -1 / 3],
        [-1 / 2, 0, -1 / 2, 1],
    ], dtype=torch.float64)
    torch.testing.assert_close(lap, expected)
    # the same from an adjacency matrix and from a mapping
    adj = torch.zeros(4, 4, dtype=torch.bool)
    for i, row in enumerate(NEIGHBOURS):
        adj[i, row] = True
    torch.testing.assert_close(laplacian_matrix(adj, dtype=torch.float64), expected)
    torch.testing.assert_close(laplacian_matrix(dict(enumerate(NEIGHBOURS)), dtype=torch.float64), expected)


def test_laplacian_loss_hand_computed():
    lap = laplacian_matrix(NEIGHBOURS)
    target = torch.zeros(1, 4, 3)
    pred = torch.zeros(1, 4, 3)
    pred[0, 0, 0] = 3.0  # delta_0 = (-3, 0, 0), all other offsets 0
    # row 0: delta_0 - mean(delta_1,2,3) = (-3,0,0) -> 9
    # row 1: 0 - (delta_0 + delta_2)/2 = (1.5,0,0) -> 2.25 ; row 2: 0 - delta_0/3 -> 1 ; row 3: same as row 1 -> 2.25
    expected = (9 + 2.25 + 1 + 2.25) / 4
    assert laplacian_loss(pred, target, lap).item() == pytest.approx(expected)


def test_laplacian_loss_is_zero_for_a_translation_but_vertex_loss_is_not():
    lap = laplacian_matrix(NEIGHBOURS)
    target = torch.randn(2, 4, 3, generator=torch.Generator().manual_seed(0))
    pred = target + torch.tensor([1.0, -2.0, 0.5])  # constant offset: smooth error
    assert laplacian_loss(pred, target, lap).item() == pytest.approx(0.0, abs=1e-10)
    assert vertex_loss(pred, target).item() == pytest.approx(1 + 4 + 0.25)


def test_losses_are_rotation_invariant_and_a_broken_loss_is_not():
    g = torch.Generator().manual_seed(1)
    target = torch.randn(3, 4, 3, generator=g, dtype=torch.float64)
    pred = torch.randn(3, 4, 3, generator=g, dtype=torch.float64)
    lap = laplacian_matrix(NEIGHBOURS, dtype=torch.float64)
    r = rz(0.7) @ torch.tensor([[1, 0, 0], [0, 0.6, -0.8], [0, 0.8, 0.6]], dtype=torch.float64)
    for loss in (vertex_loss, lambda p, t: laplacian_loss(p, t, lap)):
        torch.testing.assert_close(loss(pred @ r.T, target @ r.T), loss(pred, target))
    # negative control: a loss that weights x and y differently is not invariant
    def broken(p, t):
        return ((p - t) * torch.tensor([1.0, 2.0, 1.0], dtype=torch.float64)).pow(2).sum(-1).mean()
    assert abs(broken(pred @ r.T, target @ r.T) - broken(pred, target)) > 1e-3


def test_mesh_loss_weights_and_units():
    loss = MeshLoss(NEIGHBOURS)
    assert (loss.lambda_v, loss.lambda_l) == (LAMBDA_V, LAMBDA_L) == (1.0, 10.0)
    target = torch.zeros(1, 4, 3)
    pred = torch.zeros(1, 4, 3)
    pred[0, 0, 0] = 3.0
    out = loss(pred, target)
    assert out["vertex"].item() == pytest.approx(9 / 4)
    assert out["laplacian"].item() == pytest.approx(14.5 / 4)
    assert out["total"].item() == pytest.approx(9 / 4 + 10 * 14.5 / 4)
    assert loss(pred, target, laplacian_weight=0.0)["total"].item() == pytest.approx(9 / 4)
    in_m = MeshLoss(NEIGHBOURS, unit_mm=1000.0)(pred, target)
    assert in_m["vertex"].item() == pytest.approx(9 / 4 * 1e-6)


def test_loss_gradients_flow():
    pred = torch.zeros(1, 4, 3, requires_grad=True)
    MeshLoss(NEIGHBOURS)(pred, torch.ones(1, 4, 3))["total"].backward()
    assert pred.grad is not None and pred.grad.abs().sum() > 0


def test_shape_errors_are_clear():
    with pytest.raises(ValueError, match=r"same shape \(B, N, 3\)"):
        vertex_loss(torch.zeros(1, 4, 3), torch.zeros(1, 5, 3))
    with pytest.raises(ValueError, match="x.unsqueeze"):
        vertex_loss(torch.zeros(4, 3), torch.zeros(4, 3))
    with pytest.raises(ValueError, match="4 vertices"):
        laplacian_loss(torch.zeros(1, 4, 3), torch.zeros(1, 4, 3), torch.eye(5))
    with pytest.raises(ValueError, match="unit_mm"):
        MeshLoss(NEIGHBOURS, unit_mm=0)


# ---------------------------------------------------------------------------- joints-only samples

from eqhand.hand import template as _template  # noqa: E402
from eqhand.hand.joints import default_regressor  # noqa: E402
from eqhand.losses import HandLoss, joint_loss, template_laplacian_loss  # noqa: E402


def _hand_loss():
    t = _template()
    rest = t.rest_vertices()
    return HandLoss(t.neighbours(), default_regressor().weights, rest), torch.as_tensor(rest, dtype=torch.float32)


def test_hand_loss_is_mesh_loss_on_mesh_batches_and_joint_loss_on_joint_batches():
    loss, rest = _hand_loss()
    g = torch.Generator().manual_seed(0)
    target = rest[None].repeat(2, 1, 1) + torch.randn(2, 954, 3, generator=g)
    pred = target + torch.randn(2, 954, 3, generator=g) * 3
    a = loss(pred, target)
    b = MeshLoss(_template().neighbours())(pred, target)
    # exact by construction: on a mesh batch the hand loss is MeshLoss itself, the same operations
    assert torch.equal(a["total"], b["total"]) and a["joint"] == 0
    w = torch.as_tensor(default_regressor().weights, dtype=torch.float32)
    joints = torch.matmul(w, target)
    only = loss(pred, torch.full_like(target, float("nan")), joints=joints, has_mesh=torch.tensor([False, False]))
    assert torch.isfinite(only["total"])  # the NaN placeholder meshes are never read
    assert torch.allclose(only["joint"], joint_loss(pred, joints, w))
    # the true mesh is a zero of the joint term
    assert float(joint_loss(target, joints, w)) < 1e-6
    mixed = loss(pred, target, joints=joints, has_mesh=torch.tensor([True, False]))
    assert mixed["vertex"] > 0 and mixed["joint"] > 0
    with pytest.raises(ValueError, match="joints3d"):
        loss(pred, target, has_mesh=torch.tensor([True, False]))


def test_template_laplacian_is_rotation_invariant_and_zero_on_the_template():
    loss, rest = _hand_loss()
    lap = loss.laplacian
    q, _ = torch.linalg.qr(torch.randn(3, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64))
    q = (q * torch.sign(torch.linalg.det(q))).float()
    assert float(template_laplacian_loss(rest[None] @ q.T + 5.0, rest, lap)) < 1e-6
    bent = rest[None] + torch.randn(1, 954, 3, generator=torch.Generator().manual_seed(2)) * 2
    a = template_laplacian_loss(bent, rest, lap)
    b = template_laplacian_loss(bent @ q.T, rest, lap)
    assert a > 0.5 and torch.allclose(a, b, rtol=1e-4)
    # negative control: without the alignment (R = I) a turned template is penalised
    from eqhand.losses import laplacian_loss
    assert float(laplacian_loss(rest[None] @ q.T, rest[None], lap)) > 1.0
