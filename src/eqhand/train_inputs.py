"""What a training run trains on: the data sets, the joint regressor with the rest mesh, the camera statistics.

* :func:`open_sets`: the training split (and the validation split, when present) of a data
  directory, or the given sets; a ``max_train_samples`` prefix; an empty set is refused.
* :func:`joint_regressor_and_rest`: the template's joint regressor and rest mesh for a mesh size
  (neither for a mesh without a template).
* :func:`camera_stats`: mean focal length over width and hand depth of the first samples, stored in
  the checkpoint for ``eqhand predict``'s overlay.
"""

from __future__ import annotations

import math
import os

import numpy as np
import torch
from torch.utils.data import Dataset, Subset

from eqhand.data.splits import open_split
from eqhand.data.verification import check_dataset_root
from eqhand.errors import UsageError
from eqhand.hand.joints import JointRegressor, default_regressor
from eqhand.hand.template import template
from eqhand.presets import TrainConfig

__all__ = ["camera_stats", "joint_regressor_and_rest", "open_sets"]


def camera_stats(dataset: Dataset, n: int = 64) -> dict[str, float]:
    """Mean focal length (as a fraction of the image width) and hand-centroid depth, for predict's overlay.

    Joints-only samples (their ``vertices_cam`` NaN) give the depth of their joints' centroid instead."""
    fx, depth = [], []
    for i in range(min(n, len(dataset))):  # type: ignore[arg-type]
        s = dataset[i]
        if "K" in s and "vertices_cam" in s and "image" in s:
            fx.append(float(torch.as_tensor(s["K"])[0, 0]) / float(torch.as_tensor(s["image"]).shape[-1]))
            z = float(torch.as_tensor(s["vertices_cam"])[:, 2].mean())
            if not math.isfinite(z) and "joints3d" in s and "root" in s:
                z = float((torch.as_tensor(s["joints3d"])[:, 2] + torch.as_tensor(s["root"])[2]).mean())
            depth.append(z)
    if not fx:
        return {}
    return {"fx_over_width": float(np.mean(fx)), "centroid_depth_mm": float(np.mean(depth))}


def open_sets(cfg: TrainConfig, data: str | os.PathLike | None, train_set: Dataset | None,
              val_set: Dataset | None, train_split: str = "train") -> tuple[Dataset, Dataset | None]:
    """``(train_set, val_set)``: the given sets, or ``data``'s ``train_split`` and ``cfg.val_split`` (if present)."""
    if train_set is None:
        if data is None:
            raise UsageError("train: no training data given", expected="a data directory (data=..., --data) or a "
                             "train_set", fix="generate one with eqhand data synth")
        check_dataset_root(data, command="train")
        train_set = open_split(data, train_split, size=cfg.image_size)
        if val_set is None and cfg.val_split:
            try:
                val_set = open_split(data, cfg.val_split, size=cfg.image_size)
            except FileNotFoundError:
                val_set = None
    if cfg.max_train_samples is not None and cfg.max_train_samples < len(train_set):  # type: ignore[arg-type]
        train_set = Subset(train_set, range(cfg.max_train_samples))
    if len(train_set) == 0:  # type: ignore[arg-type]
        raise UsageError("train: the training set is empty", fix="generate samples (eqhand data synth --n-train N) "
                         "or raise --max-train-samples")
    return train_set, val_set


def joint_regressor_and_rest(n_vertices: int) -> tuple[JointRegressor | None, np.ndarray]:
    """The joint regressor and the rest mesh (mm, wrist at the origin) of the ``n_vertices`` template.

    For a mesh without a template of that size (test meshes) there is neither: joints-only data
    cannot be trained then (:class:`eqhand.losses.HandLoss` has an all-zero regressor).
    """
    try:
        return default_regressor(n_vertices), template(n_vertices).rest_vertices()
    except ValueError:
        return None, np.zeros((n_vertices, 3))
