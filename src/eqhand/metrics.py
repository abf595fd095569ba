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
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import torch

__all__ = [
    "mpvpe",
    "procrustes_align",
    "pa_mpvpe",
    "f_score",
    "mesh_metrics",
    "MetricAccumulator",
    "F_THRESHOLDS_MM",
]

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
        raise ValueError(f"f_score: threshold_mm must be a positive number of millimetres, got {threshold_mm!r}")
    p, t = _check(pred, target, "f_score")
    if align:
        p = procrustes_align(p, t)
    dist = torch.cdist(p, t)                          # (B, Np, Nt)
    precision = (dist.min(dim=2).values < threshold_mm).to(torch.float64).mean(-1)
    recall = (dist.min(dim=1).values < threshold_mm).to(torch.float64).mean(-1)
    denom = precision + recall
    return torch.where(denom > 0, 2 * precision * recall / denom.clamp_min(1e-300), torch.zeros_like(denom))


def mesh_metrics(pred: torch.Tensor, target: torch.Tensor,
                 thresholds_mm: Iterable[float] = F_THRESHOLDS_MM) -> dict[str, torch.Tensor]:
    """All metrics per sample: ``mpvpe``, ``pa_mpvpe`` and ``f@<d>mm`` for each threshold, each ``(B,)``."""
    p, t = _check(pred, target, "mesh_metrics")
    aligned = procrustes_align(p, t)
    out = {"mpvpe": mpvpe(p, t), "pa_mpvpe": mpvpe(aligned, t)}
    for d in thresholds_mm:
        out[f"f@{d:g}mm"] = f_score(aligned, t, d, align=False)
    return out


class MetricAccumulator:
    """Collects per-sample metrics over batches; :meth:`summary` gives their means (and counts).

    >>> acc = MetricAccumulator()
    >>> v = torch.zeros(2, 4, 3)
    >>> acc.update(v, v)
    >>> acc.summary()["mpvpe"]
    0.0
    """

    def __init__(self, thresholds_mm: Iterable[float] = F_THRESHOLDS_MM) -> None:
        self.thresholds_mm = tuple(thresholds_mm)
        self._values: dict[str, list[torch.Tensor]] = {}

    def update(self, pred: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
        batch = mesh_metrics(pred, target, self.thresholds_mm)
        for k, v in batch.items():
            self._values.setdefault(k, []).append(v.cpu())
        return batch

    def per_sample(self) -> dict[str, torch.Tensor]:
        return {k: torch.cat(v) for k, v in self._values.items()}

    def summary(self) -> dict[str, float]:
        if not self._values:
            raise ValueError("MetricAccumulator.summary: no batch was added; call update(pred, target) first")
        out = {k: float(torch.cat(v).mean()) for k, v in self._values.items()}
        out["count"] = int(sum(x.numel() for x in self._values["mpvpe"]))
        return out
