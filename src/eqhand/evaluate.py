r"""Evaluation on the fixed-orientation and the rotated validation sets.

The rotated protocol: the same validation hands with image and mesh rotated together about the
camera axis. The splits, their rotated views and the batches come from the data layer
(:mod:`eqhand.data.splits`, :mod:`eqhand.data.rotated`, :mod:`eqhand.data.batches`,
:mod:`eqhand.data.resize`; their names are re-exported here for older callers).

For an exactly equivariant model ``f``: ``MPVPE(f(rot x), v Rz^T) == MPVPE(f(x), v)``, so its rotated
error equals its fixed error up to rounding; a model that is not equivariant has no such tie.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import torch
from torch.utils.data import DataLoader, Dataset, Subset

from eqcheck.util.atomic import atomic_write_text
from eqhand.data.batches import collate
from eqhand.data.resize import resize_images
from eqhand.data.rotated import Rotated90, rz_camera
from eqhand.data.splits import FIXED_SPLIT, ROTATED_SPLITS, SPLITS, available_splits, open_split
from eqhand.losses import laplacian_loss, laplacian_matrix, vertex_loss
from eqhand.hand.handedness import chirality
from eqhand.hand.joints import JointRegressor, default_regressor
from eqhand.inference import predict_hand
from eqhand.metrics import JointMetricAccumulator, MetricAccumulator
from eqhand.data.errors import DataError

__all__ = [
    "SPLITS",
    "ROTATED_SPLITS",
    "FIXED_SPLIT",
    "Rotated90",
    "rz_camera",
    "resize_images",
    "collate",
    "open_split",
    "available_splits",
    "predict",
    "left_flags",
    "evaluate_model",
    "evaluate_splits",
    "summarise",
    "format_results",
    "write_json",
]

# ---------------------------------------------------------------------------------------------
# evaluation

def _model_device(model: torch.nn.Module) -> torch.device:
    for p in model.parameters():
        return p.device
    for b in model.buffers():
        return b.device
    return torch.device("cpu")


def left_flags(batch: Mapping[str, torch.Tensor]) -> torch.Tensor:
    """``(B,)`` bool: which samples are left hands (``is_left``, else the chirality of ``joints3d``, else none)."""
    if "is_left" in batch:
        return torch.as_tensor(batch["is_left"], dtype=torch.bool)
    if "joints3d" in batch:
        return torch.from_numpy(chirality(batch["joints3d"].detach().cpu().double().numpy()) < 0)
    return torch.zeros(batch["image"].shape[0], dtype=torch.bool)


@torch.no_grad()
def predict(model: torch.nn.Module, dataset: Dataset, *, image_size: int | None = None, batch_size: int = 32,
            limit: int | None = None) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
    """Run ``model`` (in eval mode) over ``dataset``: ``(pred, target, extras)`` with meshes ``(n, 954, 3)``.

    ``model`` is a right-hand model: left hands (:func:`left_flags`) are predicted as mirrored right
    hands and mirrored back (:func:`eqhand.inference.predict_hand`). ``extras`` holds ``index``,
    ``rotation_deg``, ``extra_rotation_deg``, ``joints3d`` (true joints), ``is_left`` and ``has_mesh``
    when the samples have them.
    """
    if limit is not None:
        dataset = Subset(dataset, range(min(limit, len(dataset))))  # type: ignore[arg-type]
    if len(dataset) == 0:  # type: ignore[arg-type]
        raise DataError("predict: the dataset is empty")
    was_training = model.training
    model.eval()
    device = _model_device(model)
    preds, targets, extras = [], [], {}
    try:
        loader = DataLoader(dataset, batch_size=batch_size, shuffle=False, collate_fn=collate,
                            generator=torch.Generator().manual_seed(0))  # leaves the global RNG alone
        for batch in loader:
            images = batch["image"].to(device)
            if image_size is not None:
                images = resize_images(images, image_size)
            left = left_flags(batch)
            preds.append(predict_hand(model, images, left.to(device)).float().cpu())
            targets.append(batch["vertices"])
            extras.setdefault("is_left", []).append(left)
            for k in ("index", "rotation_deg", "extra_rotation_deg", "joints3d", "has_mesh"):
                if k in batch:
                    extras.setdefault(k, []).append(batch[k])
    finally:
        model.train(was_training)
    return torch.cat(preds), torch.cat(targets), {k: torch.cat(v) for k, v in extras.items()}


def evaluate_model(model: torch.nn.Module, dataset: Dataset, *, image_size: int | None = None,
                   batch_size: int = 32, neighbours: object | None = None, limit: int | None = None,
                   per_angle: bool = False, joint_regressor: JointRegressor | None = None) -> dict[str, Any]:
    """Metrics of ``model`` on ``dataset``: mpvpe, pa_mpvpe, f@5mm, f@15mm (means) and count, and the
    joint metrics mpjpe, pa_mpjpe, auc_20_50, orientation_deg (+ median, share over 45 degrees).

    Joints are regressed from the predicted mesh (``joint_regressor``, default
    :func:`eqhand.hand.joints.default_regressor`) and compared with the samples' ``joints3d``. Samples
    without a mesh (``has_mesh`` False: joints-only data) get only the joint metrics. With
    ``neighbours`` also the losses ``vertex`` (Eq. 1) and ``laplacian`` (Eq. 2) in mm^2. With
    ``per_angle`` the metrics are also broken down by the rotation the split applied to each sample
    (``extra_rotation_deg`` when the samples carry it, as in ``val_rot45``, else ``rotation_deg``;
    rounded to 1 degree).
    """
    pred, target, extras = predict(model, dataset, image_size=image_size, batch_size=batch_size, limit=limit)
    has_mesh = extras.get("has_mesh", torch.ones(len(pred), dtype=torch.bool))
    out: dict[str, Any] = {}
    per: dict[str, torch.Tensor] = {}
    if bool(has_mesh.any()):
        acc = MetricAccumulator()
        acc.update(pred[has_mesh], target[has_mesh])
        out.update(acc.summary())
        per.update({k: v for k, v in acc.per_sample().items()})
        if neighbours is not None:
            lap = laplacian_matrix(neighbours, pred.shape[1], dtype=torch.float64)
            p, t = pred[has_mesh].double(), target[has_mesh].double()
            out["vertex"] = float(vertex_loss(p, t))
            out["laplacian"] = float(laplacian_loss(p, t, lap))
    if "joints3d" in extras:
        reg = joint_regressor if joint_regressor is not None else default_regressor(int(pred.shape[1]))
        jacc = JointMetricAccumulator()
        jacc.update(reg(pred.double()), extras["joints3d"].double())
        summary = jacc.summary()
        count = summary.pop("count")
        out.update(summary)
        out.setdefault("count", count)
        out["joint_count"] = count
        jper = jacc.per_sample()
    key = "extra_rotation_deg" if "extra_rotation_deg" in extras else "rotation_deg"
    if per_angle and key in extras:
        angles = torch.round(extras[key]) % 360
        table = {}
        for a in torch.unique(angles).tolist():
            sel = angles == a
            row = ({k: float(v[sel[has_mesh]].mean()) for k, v in per.items()}
                   if per and bool(sel[has_mesh].any()) else {})
            if "joints3d" in extras:
                row.update({k: float(v[sel].mean()) for k, v in jper.items()})
            row["count"] = int(sel.sum())
            table[f"{int(a)}"] = row
        out["per_angle"] = table
    return out


def evaluate_splits(model: torch.nn.Module, data: str | os.PathLike | Mapping[str, Dataset], *,
                    splits: Iterable[str] = SPLITS, image_size: int | None = None, batch_size: int = 32,
                    neighbours: object | None = None, limit: int | None = None,
                    progress: bool = False, joint_regressor: JointRegressor | None = None) -> dict[str, dict[str, Any]]:
    """:func:`evaluate_model` on each split: ``{split: metrics}`` (splits that are absent are skipped)."""
    if isinstance(data, Mapping):
        sets = {s: data[s] for s in splits if s in data}
    else:
        sets = {s: open_split(data, s, size=image_size) for s in available_splits(data, splits)}
    if not sets:
        raise FileNotFoundError(f"none of the splits {list(splits)} is available in {data}")
    results = {}
    for name, ds in sets.items():
        if progress:
            print(f"  evaluating {name} ({len(ds)} samples)", flush=True)  # type: ignore[arg-type]
        results[name] = evaluate_model(model, ds, image_size=image_size, batch_size=batch_size,
                                       neighbours=neighbours, limit=limit, per_angle=name == "val_rot45",
                                       joint_regressor=joint_regressor)
    return results


def summarise(results: Mapping[str, Mapping[str, Any]], metric: str = "mpvpe") -> dict[str, float | None]:
    """Table 2's two columns from :func:`evaluate_splits`' output.

    ``fixed`` = ``metric`` on ``val``; ``rotated`` = the sample-weighted mean over val_rot90/180/270
    (the paper's protocol); ``rot45`` = ``metric`` on ``val_rot45``; ``ratio`` = rotated / fixed.
    """
    def get(split: str) -> float | None:
        r = results.get(split)
        return None if r is None else float(r[metric])

    rot = [(results[s][metric], results[s]["count"]) for s in ROTATED_SPLITS if s in results]
    rotated = sum(v * n for v, n in rot) / sum(n for _, n in rot) if rot else None
    fixed = get(FIXED_SPLIT)
    return {"fixed": fixed, "rotated": rotated, "rot45": get("val_rot45"),
            "ratio": (rotated / fixed) if (rotated is not None and fixed) else None}


def format_results(results: Mapping[str, Mapping[str, Any]]) -> str:
    """The text table of :func:`evaluate_splits`' output: mesh columns where there are meshes, joint
    columns where there are joints, the per-angle lines and the fixed/rotated summaries."""
    lines = [f"{'split':<12}{'n':>6}{'MPVPE mm':>10}{'PA-MPVPE':>10}{'F@5mm':>7}{'F@15mm':>7}"
             f"{'MPJPE mm':>10}{'PA-MPJPE':>10}{'AUC20-50':>9}{'orient':>8}"]
    for split, r in results.items():
        mesh = (f"{r['mpvpe']:>10.2f}{r['pa_mpvpe']:>10.2f}{r['f@5mm']:>7.3f}{r['f@15mm']:>7.3f}" if "mpvpe" in r
                else f"{'-':>10}{'-':>10}{'-':>7}{'-':>7}")
        joint = (f"{r['mpjpe']:>10.2f}{r['pa_mpjpe']:>10.2f}{r['auc_20_50']:>9.3f}{r['orientation_deg']:>7.1f}d"
                 if "mpjpe" in r else "")
        lines.append(f"{split:<12}{r['count']:>6}{mesh}{joint}")
    for split, r in results.items():
        if r.get("per_angle"):
            angles = sorted(r["per_angle"], key=float)
            key = "mpvpe" if all("mpvpe" in r["per_angle"][a] for a in angles) else "mpjpe"
            lines.append(f"{split} per angle ({key.upper()} mm): "
                         + ", ".join(f"{a}°: {r['per_angle'][a][key]:.2f}" for a in angles))
    for metric in ("mpvpe", "mpjpe", "pa_mpjpe", "auc_20_50", "orientation_deg"):
        if not all(metric in r for r in results.values()):
            continue
        s = summarise(results, metric)
        if s["fixed"] is not None and s["rotated"] is not None:
            lines.append(f"{metric}: fixed {s['fixed']:.3f}, rotated (90/180/270) {s['rotated']:.3f}"
                         + (f", 45-degree set {s['rot45']:.3f}" if s["rot45"] is not None else "")
                         + (f", ratio {s['ratio']:.3f}" if s["ratio"] is not None else ""))
    return "\n".join(lines)


def write_json(obj: Any, path: str | os.PathLike) -> Path:
    """Write ``obj`` as indented JSON atomically (temp file + ``os.replace``)."""
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")
