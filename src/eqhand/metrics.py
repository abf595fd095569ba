r"""Mesh-reconstruction metrics of the FreiHAND protocol, in millimetres.

All functions take root-relative meshes ``pred``, ``target`` of shape ``(B, N, 3)`` (camera axes,
mm, as the model outputs them) and return one value per sample, shape ``(B,)``, computed in float64.

* **MPVPE** (the paper's "mesh error"): ``mean_i || pred_i - target_i ||``.
* **PA-MPVPE**: the MPVPE after the similarity Procrustes alignment of ``pred`` to ``target``:
  ``min_{s, R, t} mean_i || s R pred_i + t - target_i ||`` with ``R`` a proper rotation
  (``det R = +1``: reflections are guarded by the sign of ``det(U V^T)``). Invariant under any
  similarity of ``pred``: ``PA(s Q pred + t, target) == PA(pred, target)``.
* **F@d** (d = 5 mm, 15 mm), after alignment: precision P is the fraction of predicted vertices
  whose nearest true vertex is closer than ``d``, recall R the same from the true side,
  ``F = 2 P R / (P + R)`` (0 when P + R = 0).

MPVPE is invariant under a rotation applied to both meshes; the aligned metrics also under a
similarity applied to the prediction alone.

**Joint metrics** (``(B, 21, 3)`` joints in the order of :mod:`eqhand.hand.skeleton`, mm), the
field's standard:

* **MPJPE**: ``mean_k || (p_k - p_0) - (t_k - t_0) ||``, root-relative at the wrist (joint 0).
* **PA-MPJPE**: the mean joint error after the similarity Procrustes alignment of the joints.
* **3D PCK AUC 20-50 mm**: the area under the curve of the fraction of (root-relative) joints
  closer than ``d``, for ``d`` over 20..50 mm, normalised to [0, 1] (31 thresholds, trapezoid rule).
* **Orientation error**: the in-plane (image-plane, x-y) angle between the predicted and the true
  wrist -> middle-MCP direction (joint 0 -> joint 9), in degrees in [0, 180]. A diagnosis of
  whether the model read the hand's in-plane orientation.

All are invariant under a rotation about the optical axis applied to both, and under the mirror
``x -> -x`` applied to both (so left hands evaluated as mirrored right hands score the same).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import torch
from eqhand.errors import UsageError

__all__ = [
    "mpvpe",
    "procrustes_align",
    "pa_mpvpe",
    "f_score",
    "mesh_metrics",
    "MetricAccumulator",
    "F_THRESHOLDS_MM",
    "AUC_RANGE_MM",
    "mpjpe",
    "pa_mpjpe",
    "pck",
    "pck_auc",
    "orientation_error_deg",
    "joint_metrics",
    "JointMetricAccumulator",
]

#: The 3D PCK AUC range of the field (Zimmermann and Brox; Ge et al.): 20..50 mm.
AUC_RANGE_MM = (20.0, 50.0)

#: The FreiHAND F-score thresholds (5 mm and 15 mm).
F_THRESHOLDS_MM = (5.0, 15.0)


def _check(pred: torch.Tensor, target: torch.Tensor, what: str) -> tuple[torch.Tensor, torch.Tensor]:
    if not isinstance(pred, torch.Tensor) or not isinstance(target, torch.Tensor):
        raise TypeError(f"{what}: expected torch tensors of shape (B, N, 3), got "
                        f"{type(pred).__name__} and {type(target).__name__}")
    if pred.shape != target.shape or pred.ndim != 3 or pred.shape[-1] != 3:
        raise ValueError(
            f"{what}: expected prediction and target of the same shape (B, N, 3), got "
            f"{tuple(pred.shape)} and {tuple(target.shape)}; add a batch axis with x[None] for one mesh"
        )
    return pred.detach().to(torch.float64), target.detach().to(torch.float64)


def mpvpe(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean per-vertex position error (mm): ``(B,)``."""
    p, t = _check(pred, target, "mpvpe")
    return (p - t).norm(dim=-1).mean(-1)


def procrustes_align(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    r"""``s R pred + t``, the similarity transform of ``pred`` closest to ``target`` (Umeyama).

    With centred point sets ``X = pred - mean``, ``Y = target - mean`` and the SVD
    ``Y^T X = U S V^T``: ``R = U diag(1, 1, d) V^T`` with ``d = sign(det(U V^T))`` (no reflection),
    ``s = tr(S diag(1, 1, d)) / ||X||^2``, ``t = mean(target) - s R mean(pred)``.
    Returns ``(B, N, 3)`` float64.
    """
    p, t = _check(pred, target, "procrustes_align")
    mu_p = p.mean(1, keepdim=True)
    mu_t = t.mean(1, keepdim=True)
    x = p - mu_p
    y = t - mu_t
    cov = y.transpose(1, 2) @ x                       # (B, 3, 3) = sum_i y_i x_i^T
    u, s, vh = torch.linalg.svd(cov)
    d = torch.sign(torch.linalg.det(u @ vh))
    d = torch.where(d == 0, torch.ones_like(d), d)
    diag = torch.ones_like(s)
    diag[:, -1] = d
    rot = u @ torch.diag_embed(diag) @ vh             # (B, 3, 3), det = +1
    var_x = x.pow(2).sum((1, 2))
    scale = (s * diag).sum(-1) / var_x.clamp_min(torch.finfo(torch.float64).tiny)
    return scale[:, None, None] * (x @ rot.transpose(1, 2)) + mu_t


def pa_mpvpe(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """MPVPE after :func:`procrustes_align` (mm): ``(B,)``."""
    return mpvpe(procrustes_align(pred, target), target)


def f_score(pred: torch.Tensor, target: torch.Tensor, threshold_mm: float, align: bool = True) -> torch.Tensor:
    """F-score at ``threshold_mm`` (strictly closer than the threshold counts), ``(B,)`` in [0, 1].

    ``align=True`` (the FreiHAND protocol) aligns ``pred`` to ``target`` with :func:`procrustes_align`.
    """
    if not (isinstance(threshold_mm, (int, float)) and math.isfinite(threshold_mm) and threshold_mm > 0):
        raise UsageError(f"f_score: threshold_mm must be a positive number of millimetres, got {threshold_mm!r}")
    p, t = _check(pred, target, "f_score")
    if align:
        p = procrustes_align(p, t)
    return _f_from_nearest(*_nearest(p, t), threshold_mm)


def _nearest(p: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Each predicted vertex's distance to the nearest true one ``(B, Np)``, and the reverse ``(B, Nt)``."""
    dist = torch.cdist(p, t)                          # (B, Np, Nt)
    return dist.min(dim=2).values, dist.min(dim=1).values


def _f_from_nearest(to_target: torch.Tensor, to_pred: torch.Tensor, threshold_mm: float) -> torch.Tensor:
    precision = (to_target < threshold_mm).to(torch.float64).mean(-1)
    recall = (to_pred < threshold_mm).to(torch.float64).mean(-1)
    denom = precision + recall
    return torch.where(denom > 0, 2 * precision * recall / denom.clamp_min(1e-300), torch.zeros_like(denom))


def mesh_metrics(pred: torch.Tensor, target: torch.Tensor,
                 thresholds_mm: Iterable[float] = F_THRESHOLDS_MM) -> dict[str, torch.Tensor]:
    """All metrics per sample: ``mpvpe``, ``pa_mpvpe`` and ``f@<d>mm`` for each threshold, each ``(B,)``.

    The nearest-vertex distances are computed once for every threshold (the same values as
    :func:`f_score` per threshold, at half the validation's cost: the all-pairs distances dominate it).
    """
    p, t = _check(pred, target, "mesh_metrics")
    aligned = procrustes_align(p, t)
    out = {"mpvpe": mpvpe(p, t), "pa_mpvpe": mpvpe(aligned, t)}
    nearest = _nearest(aligned, t)
    for d in thresholds_mm:
        if not (isinstance(d, (int, float)) and math.isfinite(d) and d > 0):
            raise ValueError(f"mesh_metrics: thresholds must be positive numbers of millimetres, got {d!r}")
        out[f"f@{d:g}mm"] = _f_from_nearest(*nearest, d)
    return out


class MetricAccumulator:
    """Collects per-sample metrics over batches; :meth:`summary` gives their means (and counts).

    >>> acc = MetricAccumulator()
    >>> v = torch.zeros(2, 4, 3)
    >>> _ = acc.update(v, v)
    >>> acc.summary()["mpvpe"]
    0.0
    """

    def __init__(self, thresholds_mm: Iterable[float] = F_THRESHOLDS_MM) -> None:
        self.thresholds_mm = tuple(thresholds_mm)
        self._values: dict[str, list[torch.Tensor]] = {}

    def _metrics(self, pred: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
        return mesh_metrics(pred, target, self.thresholds_mm)

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
        batch = self._metrics(pred, target)
        for k, v in batch.items():
            self._values.setdefault(k, []).append(v.cpu())
        return batch

    def per_sample(self) -> dict[str, torch.Tensor]:
        return {k: torch.cat(v) for k, v in self._values.items()}

    def _per_sample_or_raise(self) -> dict[str, torch.Tensor]:
        if not self._values:
            raise ValueError(f"{type(self).__name__}.summary: no batch was added; call update(pred, target) first")
        return self.per_sample()

    def summary(self) -> dict[str, float]:
        per = self._per_sample_or_raise()
        out = {k: float(v.mean()) for k, v in per.items()}
        out["count"] = int(per["mpvpe"].numel())
        return out


def _check_joints(pred: torch.Tensor, target: torch.Tensor, what: str) -> tuple[torch.Tensor, torch.Tensor]:
    p, t = _check(pred, target, what)
    if p.shape[1] != 21:
        raise ValueError(f"{what}: expected 21 joints (B, 21, 3), got {tuple(pred.shape)}; regress them from the "
                         f"mesh with eqhand.hand.joints.default_regressor()")
    return p - p[:, :1], t - t[:, :1]


def mpjpe(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Root-relative (wrist) mean per-joint position error (mm): ``(B,)``."""
    p, t = _check_joints(pred, target, "mpjpe")
    return (p - t).norm(dim=-1).mean(-1)


def pa_mpjpe(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean joint error after Procrustes alignment (mm): ``(B,)``."""
    p, t = _check_joints(pred, target, "pa_mpjpe")
    return mpvpe(procrustes_align(p, t), t)


def pck(pred: torch.Tensor, target: torch.Tensor, thresholds_mm) -> torch.Tensor:
    """Fraction of root-relative joints closer than each threshold: ``(B, T)``."""
    p, t = _check_joints(pred, target, "pck")
    d = (p - t).norm(dim=-1)                                   # (B, 21)
    th = torch.as_tensor(thresholds_mm, dtype=torch.float64)
    return (d[:, :, None] <= th[None, None, :]).to(torch.float64).mean(1)


def pck_auc(pred: torch.Tensor, target: torch.Tensor, lo_mm: float = AUC_RANGE_MM[0], hi_mm: float = AUC_RANGE_MM[1],
            steps: int = 31) -> torch.Tensor:
    """Area under the 3D PCK curve over ``[lo_mm, hi_mm]``, normalised to [0, 1]: ``(B,)``."""
    if not (0 <= lo_mm < hi_mm) or steps < 2:
        raise UsageError(f"pck_auc: need 0 <= lo_mm < hi_mm and steps >= 2, got {lo_mm}, {hi_mm}, {steps}")
    th = torch.linspace(lo_mm, hi_mm, steps, dtype=torch.float64)
    curve = pck(pred, target, th)
    return torch.trapezoid(curve, th, dim=-1) / (hi_mm - lo_mm)


def orientation_error_deg(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """In-plane angle (degrees, [0, 180]) between predicted and true wrist -> middle MCP directions: ``(B,)``."""
    p, t = _check_joints(pred, target, "orientation_error_deg")
    a = torch.atan2(p[:, 9, 1], p[:, 9, 0])
    b = torch.atan2(t[:, 9, 1], t[:, 9, 0])
    d = torch.remainder(a - b + math.pi, 2 * math.pi) - math.pi
    return d.abs() * (180.0 / math.pi)


def joint_metrics(pred: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
    """``mpjpe``, ``pa_mpjpe``, ``auc_20_50`` and ``orientation_deg`` per sample, each ``(B,)``."""
    return {"mpjpe": mpjpe(pred, target), "pa_mpjpe": pa_mpjpe(pred, target), "auc_20_50": pck_auc(pred, target),
            "orientation_deg": orientation_error_deg(pred, target)}


class JointMetricAccumulator(MetricAccumulator):
    """:func:`joint_metrics` over batches; :meth:`summary` gives means, the median orientation error,
    the share of samples whose orientation is more than 45 degrees off, and the count."""

    def __init__(self) -> None:
        self._values = {}

    def _metrics(self, pred: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
        return joint_metrics(pred, target)

    def summary(self) -> dict[str, float]:
        per = self._per_sample_or_raise()
        out = {k: float(v.mean()) for k, v in per.items()}
        o = per["orientation_deg"]
        out["orientation_median_deg"] = float(o.median())
        out["orientation_over_45"] = float((o > 45.0).to(torch.float64).mean())
        out["count"] = int(o.numel())
        return out
