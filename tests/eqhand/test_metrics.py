"""MPVPE, PA-MPVPE (similarity Procrustes with the reflection guard) and F-scores, by hand."""

import math

import pytest
import torch

from eqhand.metrics import (F_THRESHOLDS_MM, MetricAccumulator, f_score, mesh_metrics, mpvpe, pa_mpvpe,
                            procrustes_align)


def random_rotation(g):
    q = torch.randn(4, generator=g, dtype=torch.float64)
    w, x, y, z = q / q.norm()
    return torch.tensor([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ], dtype=torch.float64)


@pytest.fixture
def mesh():
    return 40 * torch.randn(2, 50, 3, generator=torch.Generator().manual_seed(0), dtype=torch.float64)


def test_identity_gives_zero(mesh):
    assert mpvpe(mesh, mesh).tolist() == [0.0, 0.0]  # exact by construction: x - x = 0
    assert pa_mpvpe(mesh, mesh).max().item() < 1e-9
    assert f_score(mesh, mesh, 5.0).tolist() == [1.0, 1.0]  # exact by construction: a ratio of counts, all within


def test_mpvpe_hand_computed():
    target = torch.zeros(1, 3, 3)
    pred = torch.tensor([[[3.0, 4.0, 0.0], [0.0, 0.0, 2.0], [0.0, 0.0, 0.0]]])
    assert mpvpe(pred, target).item() == pytest.approx((5 + 2 + 0) / 3)


def test_known_similarity_is_removed_by_procrustes(mesh):
    g = torch.Generator().manual_seed(3)
    r = random_rotation(g)
    moved = 1.7 * mesh @ r.T + torch.tensor([10.0, -20.0, 5.0], dtype=torch.float64)
    assert mpvpe(moved, mesh).min().item() > 10  # a large raw error ...
    assert pa_mpvpe(moved, mesh).max().item() < 1e-9  # ... that alignment removes exactly
    torch.testing.assert_close(procrustes_align(moved, mesh), mesh)


def test_reflection_is_not_aligned_away(mesh):
    # A mirror image is not a similarity: the guarded Procrustes must leave an error,
    # the unguarded one (R = U V^T, det -1) would align it perfectly.
    mirrored = mesh * torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64)
    assert pa_mpvpe(mirrored, mesh).min().item() > 1.0
    x = mirrored - mirrored.mean(1, keepdim=True)
    y = mesh - mesh.mean(1, keepdim=True)
    u, s, vh = torch.linalg.svd(y.transpose(1, 2) @ x)
    r = u @ vh
    assert torch.linalg.det(r).lt(0).all()  # the unguarded solution is the reflection ...
    unguarded = (s.sum(-1) / x.pow(2).sum((1, 2)))[:, None, None] * x @ r.transpose(1, 2) + mesh.mean(1, keepdim=True)
    assert mpvpe(unguarded, mesh).max().item() < 1e-9  # ... which would hide the mirror completely
    aligned = procrustes_align(mirrored, mesh)
    xa = aligned - aligned.mean(1, keepdim=True)
    # the applied map is a proper rotation times a positive scale: det of the fitted linear map > 0
    fit = torch.linalg.lstsq(x, xa).solution
    assert torch.linalg.det(fit).gt(0).all()


def test_procrustes_scale_matches_closed_form():
    # pred = target / 2: the best similarity is a scale of 2
    target = torch.tensor([[[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 2]]], dtype=torch.float64)
    pred = target / 2 + 7
    torch.testing.assert_close(procrustes_align(pred, target), target)


def test_pa_is_invariant_to_similarity_of_the_prediction(mesh):
    g = torch.Generator().manual_seed(5)
    pred = mesh + 3 * torch.randn(mesh.shape, generator=g, dtype=torch.float64)
    r = random_rotation(g)
    torch.testing.assert_close(pa_mpvpe(0.5 * pred @ r.T - 4, mesh), pa_mpvpe(pred, mesh))


def test_f_score_tiny_example():
    # 4 true points on a line at 0, 10, 20, 30 mm; prediction: 3 points at 1, 12, 50 (no alignment).
    target = torch.tensor([[[0.0, 0, 0], [10, 0, 0], [20, 0, 0], [30, 0, 0]]])
    pred = torch.tensor([[[1.0, 0, 0], [12, 0, 0], [50, 0, 0], [50, 0, 0]]])
    # nearest true for each pred: 1, 2, 20, 20 -> precision@5 = 2/4 ; nearest pred for each true: 1, 2, 8, 18
    # -> recall@5 = 2/4 ; at 15: precision 2/4, recall 3/4
    p5, r5 = 0.5, 0.5
    p15, r15 = 0.5, 0.75
    assert f_score(pred, target, 5.0, align=False).item() == pytest.approx(2 * p5 * r5 / (p5 + r5))
    assert f_score(pred, target, 15.0, align=False).item() == pytest.approx(2 * p15 * r15 / (p15 + r15))
    # threshold is strict: a distance of exactly 2 does not count at 2
    assert f_score(pred, target, 2.0, align=False).item() == pytest.approx(2 * 0.25 * 0.25 / 0.5)
    # far away: both zero, F = 0 (no division by zero)
    assert f_score(pred + 1000, target, 5.0, align=False).item() == 0.0  # exact by construction: no point within


def test_mesh_metrics_and_accumulator(mesh):
    noisy = mesh + torch.randn(mesh.shape, generator=torch.Generator().manual_seed(9), dtype=torch.float64)
    m = mesh_metrics(noisy, mesh)
    assert set(m) == {"mpvpe", "pa_mpvpe"} | {f"f@{d:g}mm" for d in F_THRESHOLDS_MM}
    assert (m["pa_mpvpe"] <= m["mpvpe"] + 1e-12).all()  # alignment never increases the error
    assert (m["f@15mm"] >= m["f@5mm"]).all()
    acc = MetricAccumulator()
    acc.update(noisy[:1], mesh[:1])
    acc.update(noisy[1:], mesh[1:])
    s = acc.summary()
    assert s["count"] == 2
    assert s["mpvpe"] == pytest.approx(m["mpvpe"].mean().item())
    # noise of std 1 mm per axis: mean distance sqrt(8/pi) ~ 1.6 mm
    assert 1.2 < s["mpvpe"] < 2.0
    assert math.isclose(s["f@15mm"], 1.0)


def test_errors():
    with pytest.raises(ValueError, match=r"\(B, N, 3\)"):
        mpvpe(torch.zeros(3, 3), torch.zeros(3, 3))
    with pytest.raises(ValueError, match="positive"):
        f_score(torch.zeros(1, 3, 3), torch.zeros(1, 3, 3), -1.0)
    with pytest.raises(ValueError, match="update"):
        MetricAccumulator().summary()


# ---------------------------------------------------------------------------- joint metrics

from eqhand.metrics import (JointMetricAccumulator, mpjpe, orientation_error_deg, pa_mpjpe,  # noqa: E402
                            pck_auc)


def _joints(b=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    j = torch.randn(b, 21, 3, generator=g, dtype=torch.float64) * 40.0
    j[:, 9] = torch.tensor([0.0, -90.0, 5.0], dtype=torch.float64)  # middle MCP up the image
    return j - j[:, :1]


def test_joint_metrics_zero_on_equal_and_root_relative():
    j = _joints()
    assert torch.all(mpjpe(j, j) == 0) and torch.all(pa_mpjpe(j, j) < 1e-9)  # mpjpe: exact by construction, x - x = 0
    # the AUC is a trapezoid sum over the thresholds (computed: to rounding); the orientation error of
    # equal joints is atan2(.) - atan2(.) of the same values, exact by construction
    assert torch.allclose(pck_auc(j, j), torch.ones(3, dtype=torch.float64), rtol=0, atol=1e-12)
    assert torch.all(orientation_error_deg(j, j) == 0)
    shifted = j + torch.tensor([5.0, -7.0, 300.0], dtype=torch.float64)  # another root position
    assert torch.allclose(mpjpe(shifted, j), torch.zeros(3, dtype=torch.float64), atol=1e-9)


def test_mpjpe_and_auc_known_values():
    j = _joints()
    off = j.clone()
    off[:, 1:] += torch.tensor([0.0, 0.0, 29.5], dtype=torch.float64)  # 20 of 21 joints 29.5 mm off
    assert torch.allclose(mpjpe(off, j), torch.full((3,), 29.5 * 20 / 21, dtype=torch.float64))
    # PCK is 1/21 below 29.5 mm and 1 from there on (31-point trapezoid over 20..50 mm)
    th = torch.linspace(20, 50, 31, dtype=torch.float64)
    curve = torch.where(th >= 30, 1.0, 1 / 21)
    expect = torch.trapezoid(curve, th) / 30
    assert torch.allclose(pck_auc(off, j), expect.expand(3))
    assert 0.6 < float(expect) < 0.72


def test_orientation_error_is_the_in_plane_angle():
    j = _joints()
    r = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)  # 90 deg about z
    assert torch.allclose(orientation_error_deg(j @ r.T, j), torch.full((3,), 90.0, dtype=torch.float64))
    assert torch.allclose(orientation_error_deg(-j, j), torch.full((3,), 180.0, dtype=torch.float64))
    # the PA metric does not see a rotation of the prediction, MPJPE does
    assert torch.all(pa_mpjpe(j @ r.T, j) < 1e-6) and torch.all(mpjpe(j @ r.T, j) > 10)


def test_joint_metrics_invariant_under_joint_rotation_and_mirror():
    p, t = _joints(seed=1), _joints(seed=2)
    c, s = math.cos(0.7), math.sin(0.7)
    rz = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    m = torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64)
    for f in (lambda x: x @ rz.T, lambda x: x * m):
        for metric in (mpjpe, pa_mpjpe, pck_auc, orientation_error_deg):
            assert torch.allclose(metric(f(p), f(t)), metric(p, t), atol=1e-9), metric.__name__


def test_joint_accumulator_and_errors():
    acc = JointMetricAccumulator()
    j = _joints()
    acc.update(j, j)
    r = torch.tensor([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    acc.update(j @ r.T, j)
    s = acc.summary()
    assert s["count"] == 6 and s["orientation_over_45"] == 0.5 and s["orientation_deg"] == pytest.approx(90.0)
    with pytest.raises(ValueError, match="21 joints"):
        mpjpe(torch.zeros(1, 20, 3), torch.zeros(1, 20, 3))
    with pytest.raises(ValueError, match="no batch"):
        JointMetricAccumulator().summary()
