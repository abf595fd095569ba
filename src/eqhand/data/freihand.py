"""Joints-only data in the FreiHAND-style layout: images + per-image intrinsics + 3D joints in JSON.

Layout (``root``)::

    training/rgb/00000000.jpg ...    square RGB crops (FreiHAND: 224 x 224)
    training_K.json                  [n][3][3] camera intrinsics of each crop (pixels)
    training_xyz.json                [n][21][3] joints in the camera frame, metres
    evaluation/rgb/..., evaluation_K.json, evaluation_xyz.json   (the same for prefix="evaluation")

Joint order: wrist, thumb 1-4, index 1-4, middle, ring, little (the order of
:mod:`eqhand.hand.skeleton`). When there are more images than annotations (FreiHAND repeats its
32560 training hands under four backgrounds) image ``i`` uses annotation ``i mod n``.

Samples are the dict of docs/CONVENTIONS.md with ``has_mesh = False`` (``vertices`` NaN, ``mask``
all False), joints converted to mm and made root-relative at the wrist, ``is_left`` from the joints'
chirality. ``recentre=True`` (default) re-renders each crop through the virtual camera whose
principal point is the image centre (:func:`eqhand.data.realworld.virtual_camera`), as for Ge et
al.'s set, so that quarter turns of the image and ``Rz(-90 k)`` of the joints stay an exact pair.
Errors name the file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from torch.utils.data import Dataset

from ..hand.handedness import chirality
from ..render import project_with_K
from .errors import DataFileError
from .realworld import N_VERTICES, read_square_crop, virtual_camera, warp_to_virtual
from .samples import record_to_sample
from .errors import DataError

__all__ = ["FreiHandDataset", "looks_like_freihand"]


def looks_like_freihand(path: str | os.PathLike, prefix: str = "training") -> bool:
    p = Path(path)
    return (p / f"{prefix}_K.json").is_file() and (p / f"{prefix}_xyz.json").is_file()


def _read_json_array(path: Path, shape_tail: tuple[int, ...], what: str) -> np.ndarray:
    if not path.is_file():
        raise DataFileError(path, f"is missing: expected {what} in the FreiHAND-style layout (images + K + xyz JSON)")
    try:
        arr = np.asarray(json.loads(path.read_text()), dtype=np.float64)
    except (ValueError, TypeError) as exc:
        raise DataFileError(path, f"is not a JSON array of numbers ({exc})") from None
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        raise DataFileError(path, f"has shape {arr.shape}, expected (n, {', '.join(map(str, shape_tail))}) ({what})")
    if not np.all(np.isfinite(arr)):
        raise DataFileError(path, "contains NaN/inf")
    return arr


class FreiHandDataset(Dataset):
    """A FreiHAND-style joints-only set (module docstring); ``indices`` a sequence or None (all)."""

    def __init__(self, root: str | os.PathLike, prefix: str = "training", indices=None, size: int | None = None,
                 recentre: bool = True, fill: float = 0.0):
        self.root = Path(root)
        if not self.root.is_dir():
            raise DataFileError(self.root, "does not exist or is not a folder: expected a FreiHAND-style set "
                                           f"({prefix}/rgb/, {prefix}_K.json, {prefix}_xyz.json)")
        self.K = _read_json_array(self.root / f"{prefix}_K.json", (3, 3), "one 3x3 intrinsics matrix per image")
        self.xyz = _read_json_array(self.root / f"{prefix}_xyz.json", (21, 3), "21 joints per image, metres")
        if len(self.K) != len(self.xyz):
            raise DataFileError(self.root / f"{prefix}_K.json", f"lists {len(self.K)} cameras but "
                                                                 f"{prefix}_xyz.json {len(self.xyz)} hands")
        rgb = self.root / prefix / "rgb"
        if not rgb.is_dir():
            raise DataFileError(rgb, "is missing: the images go in PREFIX/rgb/00000000.jpg ...")
        self.images = sorted(p for p in rgb.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))
        if not self.images:
            raise DataFileError(rgb, "holds no .jpg/.png images")
        n = len(self.images)
        self.indices = list(range(n)) if indices is None else [int(i) for i in indices]
        bad = [i for i in self.indices if not 0 <= i < n]
        if bad:
            raise DataError(f"indices {bad[:5]} out of range: {rgb} holds {n} images")
        self.size, self.recentre, self.fill = size, bool(recentre), float(fill)
        self.has_meshes = False

    def __len__(self) -> int:
        return len(self.indices)

    def record(self, k: int) -> dict:
        i = self.indices[k]
        path = self.images[i]
        image = read_square_crop(path)
        a = i % len(self.K)
        K, joints = self.K[a].copy(), self.xyz[a] * 1000.0
        size = image.shape[0]
        if self.recentre:
            R, Kv = virtual_camera(K, size)
            image = np.clip(np.round(warp_to_virtual(image, K, R, Kv, fill=self.fill)), 0, 255).astype(np.uint8)
            joints, K = joints @ R.T, Kv
        root = joints[0]
        nan = np.full((N_VERTICES, 3), np.nan, dtype=np.float32)
        return {"image": image, "mask": np.zeros((size, size), dtype=bool), "vertices": nan, "vertices_cam": nan,
                "joints3d": (joints - root).astype(np.float32), "joints2d": project_with_K(joints, K).astype(np.float32),
                "K": K.astype(np.float32), "root": root.astype(np.float32), "rotation_deg": 0.0,
                "extra_rotation_deg": 0.0, "index": i, "has_mesh": False, "is_left": bool(chirality(joints) < 0)}

    def __getitem__(self, k: int) -> dict:
        rec = self.record(k)
        sample = record_to_sample(rec, self.size)
        sample["has_mesh"], sample["is_left"] = False, rec["is_left"]
        return sample
