"""Joint metrics and handedness in eqhand.evaluate: left hands are evaluated as mirrored right hands
(the metrics are mirror-invariant, so a left set scores what its mirrored right set scores), joints
come from the regressor, joints-only samples get joint metrics only."""

import math

import torch
from torch.utils.data import Dataset

from eqhand.data.dataset import make_synthetic
from eqhand.data.synthetic import SynthConfig
from eqhand.evaluate import evaluate_model, left_flags
from eqhand.hand.handedness import to_right_hand


class TinyCNN(torch.nn.Module):
    def __init__(self, size=16):
        super().__init__()
        torch.manual_seed(0)
        self.conv = torch.nn.Conv2d(3, 4, 3, padding=1)
        self.lin = torch.nn.Linear(4 * size * size, 954 * 3)

    def forward(self, x):
        return self.lin(torch.relu(self.conv(x)).flatten(1)).reshape(-1, 954, 3) * 30.0


class Mapped(Dataset):
    def __init__(self, base, fn):
        self.base, self.fn = base, fn

    def __len__(self):
        return len(self.base)

    def __getitem__(self, i):
        return self.fn(self.base[i])


LEFT = make_synthetic(4, size=16, seed=3, config=SynthConfig(left_fraction=1.0))


def test_left_set_scores_like_its_mirrored_right_set():
    model = TinyCNN()
    right = Mapped(LEFT, lambda s: {**to_right_hand(s), "is_left": False})
    assert bool(left_flags({"joints3d": torch.stack([LEFT[i]["joints3d"] for i in range(4)])}).all())
    a = evaluate_model(model, LEFT, batch_size=2)
    b = evaluate_model(model, right, batch_size=2)
    for k in ("mpvpe", "pa_mpvpe", "mpjpe", "pa_mpjpe", "auc_20_50", "orientation_deg"):
        assert math.isclose(a[k], b[k], rel_tol=1e-5, abs_tol=1e-4), k
    # negative control: a model that always answers one right hand; calling the left hands right
    # (no mirroring) leaves a reflection that no proper rotation aligns
    const = Constant(right[0]["vertices"])
    good = evaluate_model(const, LEFT, batch_size=2)
    wrong = evaluate_model(const, Mapped(LEFT, lambda s: {**s, "is_left": False}), batch_size=2)
    assert wrong["pa_mpjpe"] > good["pa_mpjpe"] + 3.0


class Constant(torch.nn.Module):
    def __init__(self, mesh):
        super().__init__()
        self.register_buffer("mesh", mesh.clone())

    def forward(self, x):
        return self.mesh.expand(x.shape[0], -1, -1)


def test_joint_metrics_and_joints_only_samples():
    model = TinyCNN()
    r = evaluate_model(model, LEFT, batch_size=4)
    assert {"mpjpe", "pa_mpjpe", "auc_20_50", "orientation_deg", "orientation_median_deg"} <= set(r)
    assert r["count"] == r["joint_count"] == 4 and 0.0 <= r["auc_20_50"] <= 1.0
    nan = float("nan")
    only = Mapped(LEFT, lambda s: {**s, "vertices": torch.full_like(s["vertices"], nan), "has_mesh": False})
    j = evaluate_model(model, only, batch_size=4)
    assert "mpvpe" not in j and j["count"] == 4
    for k in ("mpjpe", "pa_mpjpe", "auc_20_50", "orientation_deg"):
        assert math.isclose(j[k], r[k], rel_tol=1e-6), k
