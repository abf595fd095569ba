r"""The real-photo protocol's data and measurements: joints-only training sets, the evaluation views,
the joint-regressor adaptation, and the 45-degree cost split into the input's share and the model's.

A **target** is either Ge et al.'s set in its public layout (``params.mat``, ``pose_gt.mat``,
``images/``; re-centred crops, joints only, its 500 / 83 split) or a synthetic dataset folder of
``eqhand data synth`` standing in for it (the proxy of docs/TRAINING.md: its ``train`` split seen as
joints only through :class:`eqhand.data.joints_only.JointsOnly`, its ``val`` split as the 83 photos).
The same code runs on both, so the real photos are measured by the command the proxy was.

Evaluation views of the validation photos (all from the photos at their own resolution; each view
is reduced to the model's input size afterwards, by block averaging where the sizes divide):

* ``val``; ``val_rot90/180/270``: exact quarter turns (Table 2's rotated column is their mean);
* ``val_rot45``: every multiple of 45 degrees, the odd ones **interpolated at the photo's
  resolution** (:class:`eqhand.data.rotated45.Rotated45`), as a real photo must be;
* ``roundtrip45``: each photo turned by 45 degrees and back (:mod:`eqhand.data.roundtrip45`);
* ``val_rot45_rendered`` (synthetic targets only): the generator's own re-renders at 45 degrees.

With MPJPE ``E_0`` on ``val``, ``E_rt`` on ``roundtrip45`` and ``E_45`` on the odd multiples of
``val_rot45``: ``E_45 - E_0 = (E_rt - E_0) + (E_45 - E_rt)``, the interpolation's share plus the
model's (:func:`split_45`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from eqhand.data.dataset import SynthDataset
from eqhand.data.joints_only import JointsOnly
from eqhand.data.realworld import RealWorldDataset, looks_like_ge2019, read_square_crop
from eqhand.data.resize import SizeNotDivisible
from eqhand.data.rotated import Rotated90
from eqhand.data.rotated45 import Rotated45
from eqhand.data.roundtrip45 import RoundTrip45
from eqhand.errors import UsageError
from eqhand.evaluate import predict
from eqhand.hand.joints import JointRegressor, adapt_regressor
from eqhand.metrics import JointMetricAccumulator

__all__ = ["Memo", "target_kind", "training_set", "validation_set", "evaluation_sets", "adapt_joint_regressor",
           "joint_results", "split_45", "ODD_ANGLES"]

ODD_ANGLES = ("45", "135", "225", "315")


class Memo(Dataset):
    """``base`` with each sample computed once (decoding and re-centring a photo is the slow part)."""

    def __init__(self, base: Dataset) -> None:
        self.base = base
        self._cache: dict[int, dict[str, Any]] = {}

    def __len__(self) -> int:
        return len(self.base)  # type: ignore[arg-type]

    def __getitem__(self, i: int) -> dict[str, Any]:
        i = int(i) % len(self)
        if i not in self._cache:
            self._cache[i] = self.base[i]
        return dict(self._cache[i])


def target_kind(path: str | os.PathLike) -> str:
    """``"ge2019"`` (the public layout) or ``"synthetic"`` (an ``eqhand data synth`` folder); else an error."""
    p = Path(path)
    if looks_like_ge2019(p):
        return "ge2019"
    if (p / "train" / "manifest.json").is_file() and (p / "val" / "manifest.json").is_file():
        return "synthetic"
    raise UsageError(f"{p} is neither Ge et al.'s real-world set nor a synthetic dataset",
                     expected="a folder with params.mat, pose_gt.mat and images/ (Ge et al. 2019's public layout), "
                              "or one written by `eqhand data synth` (train/ and val/ with manifests)",
                     found=", ".join(sorted(q.name for q in p.iterdir())) if p.is_dir() else "no such folder",
                     fix="pass REAL=<the folder that holds params.mat>")


def _synthetic(folder: Path, size: int | None) -> Dataset:
    try:
        return SynthDataset(folder, size=size, cache=True)
    except SizeNotDivisible:  # e.g. 96 px from 256: read at the stored size, resized per batch
        return SynthDataset(folder, cache=True)


def _real(root: Path, split: str, size: int | None) -> Dataset:
    """Ge et al.'s ``split`` (re-centred crops, joints only), block-averaged to ``size`` where it divides
    the crops' size (else at their size, resized per batch like :func:`_synthetic`)."""
    full = RealWorldDataset(root, indices=split, recentre=True, meshes=False)
    if size is None or len(full) == 0:
        return full
    stored = read_square_crop(full.root / full.params.image_paths[full.indices[0]]).shape[0]
    return RealWorldDataset(root, indices=split, recentre=True, size=size, meshes=False) if stored % size == 0 else full


def training_set(path: str | os.PathLike, size: int) -> Dataset:
    """The target's 500 training photos as joints-only samples (at ``size`` where it divides the stored size).

    Ge et al.'s meshes are never used here, even when ``real_hand_3D_mesh/`` is present: they are on
    another topology than the model's template, and the protocol is fine-tuning on joints."""
    p = Path(path)
    if target_kind(p) == "ge2019":
        return Memo(_real(p, "train", size))
    return Memo(JointsOnly(_synthetic(p / "train", size)))


def validation_set(path: str | os.PathLike) -> Dataset:
    """The target's 83 validation photos at their own resolution, joints only (see :func:`training_set`)."""
    p = Path(path)
    if target_kind(p) == "ge2019":
        return Memo(_real(p, "val", None))
    return Memo(JointsOnly(_synthetic(p / "val", None)))


def evaluation_sets(path: str | os.PathLike, val: Dataset | None = None, size: int | None = None) -> dict[str, Dataset]:
    """The views of the module docstring, by name. With ``size`` (the model's input size) also
    ``val_rot45_small``: the odd multiples interpolated after the reduction to ``size`` (what ``eqhand
    eval`` does), to measure what interpolating at the photo's resolution saves."""
    p = Path(path)
    val = val if val is not None else validation_set(p)
    sets: dict[str, Dataset] = {"val": val}
    for k in (1, 2, 3):
        sets[f"val_rot{90 * k}"] = Rotated90(val, k)
    sets["val_rot45"] = Rotated45(val)  # 8 x 83 photos at full size: computed when read, not kept
    sets["roundtrip45"] = Memo(RoundTrip45(val))
    if size is not None:
        kind = target_kind(p)
        small = _real(p, "val", size) if kind == "ge2019" else JointsOnly(_synthetic(p / "val", size))
        sets["val_rot45_small"] = Rotated45(Memo(small))
    if target_kind(p) == "synthetic" and (p / "val_rot45" / "manifest.json").is_file():
        sets["val_rot45_rendered"] = JointsOnly(_synthetic(p / "val_rot45", None))
    return sets


def adapt_joint_regressor(model: torch.nn.Module, train: Dataset, image_size: int,
                          topology_hash: str) -> tuple[JointRegressor, dict[str, Any]]:
    """Refit the vertex -> joint regressor on the model's meshes for the training photos and their joints.

    The target's own joint definition (Ge et al.'s knuckles sit closer to the wrist than the
    procedural skeleton's) is learnt from the training split only; the residual is held out on the
    last 15 % of it (:func:`eqhand.hand.joints.adapt_regressor`)."""
    pred, _, extras = predict(model, train, image_size=image_size)
    return adapt_regressor(pred.double(), extras["joints3d"].double(), topology_hash,
                           source=f"adapted on the training split ({len(pred)} photos, the model's meshes)")


def joint_results(model: torch.nn.Module, sets: Mapping[str, Dataset], image_size: int,
                  regressors: Mapping[str, JointRegressor], batch_size: int = 32,
                  keep: tuple[str, ...] = ()) -> tuple[dict[str, dict[str, Any]], dict[str, np.ndarray]]:
    """``({regressor: {view: joint metrics}}, {view: predicted meshes})``: each view predicted once,
    ``per_angle`` and ``odd`` for the 45-degree views, the meshes kept for the views in ``keep``."""
    out: dict[str, dict[str, Any]] = {name: {} for name in regressors}
    kept: dict[str, np.ndarray] = {}
    for view, ds in sets.items():
        pred, _, extras = predict(model, ds, image_size=image_size, batch_size=batch_size)
        if view in keep:
            kept[view] = pred.numpy().astype(np.float32)
        truth = extras["joints3d"].double()
        angles = torch.round(extras.get("extra_rotation_deg", torch.zeros(len(pred)))) % 360
        for name, reg in regressors.items():
            acc = JointMetricAccumulator()
            acc.update(reg(pred.double()), truth)
            r: dict[str, Any] = acc.summary()
            if view.startswith("val_rot45"):  # val_rot45, val_rot45_small, val_rot45_rendered
                per = acc.per_sample()
                r["per_angle"] = {str(int(a)): {k: float(v[angles == a].mean()) for k, v in per.items()}
                                  for a in torch.unique(angles).tolist()}
                r["odd"] = {k: float(np.mean([r["per_angle"][a][k] for a in ODD_ANGLES if a in r["per_angle"]]))
                            for k in per}
            out[name][view] = r
    return out, kept


def split_45(results: Mapping[str, Mapping[str, Any]], metric: str = "mpjpe") -> dict[str, float]:
    """The 45-degree cost (odd multiples against ``val``) and its two shares (module docstring), in mm."""
    e0 = float(results["val"][metric])
    e45 = float(results["val_rot45"]["odd"][metric])
    ert = float(results["roundtrip45"][metric])
    out = {"fixed": e0, "odd45": e45, "roundtrip": ert, "cost": e45 - e0, "interpolation_share": ert - e0,
           "model_share": e45 - ert}
    if "val_rot45_small" in results:
        out["odd45_interpolated_at_input_size"] = float(results["val_rot45_small"]["odd"][metric])
    if "val_rot45_rendered" in results:
        rendered = float(results["val_rot45_rendered"]["odd"][metric])
        out["odd45_rendered"] = rendered
        out["interpolated_minus_rendered"] = e45 - rendered
    return out
