"""The sample dict every dataset yields, from a numpy record (docs/CONVENTIONS.md)::

    image (3, H, W) float32 in [0, 1]   mask (H, W) bool
    vertices (954, 3) float32 (mm, root-relative)   vertices_cam (954, 3) float32 (mm, camera)
    joints3d (21, 3) float32   joints2d (21, 2) float32 (pixels, (u, v))   K (3, 3) float32
    root (3,) float32   rotation_deg float   index int
    extra_rotation_deg float (added: the turn on top of the upright range, 0 for train/val,
                              90/180/270 in val_rotK, 45 k in val_rot45; per-angle evaluation)

**Downsampling** (``size``, e.g. 64 for the CPU schedule): images are reduced by exact ``k x k``
block averaging of the stored 8-bit pixels (:mod:`eqhand.data.resize`: integer sums, so the
result does not depend on the orientation and 90-degree rotations still commute exactly with
it), the mask by majority over the block (``2 * count >= k * k``), and the intrinsics and 2D
joints follow (:func:`eqhand.render.downsample_intrinsics`). ``size`` must divide the stored size.

Both loaders (:mod:`eqhand.data.dataset`, :mod:`eqhand.data.realworld`) import this module and
neither imports the other's internals.
"""

from __future__ import annotations

import numpy as np
import torch

from ..render import downsample_intrinsics, downsample_pixels
from .resize import block_average_uint8, block_factor, block_sums

__all__ = ["SAMPLE_KEYS", "downsample_record", "record_to_sample"]

SAMPLE_KEYS = ("image", "mask", "vertices", "vertices_cam", "joints3d", "joints2d", "K", "root",
               "rotation_deg", "index", "extra_rotation_deg")
"""The keys of every sample dict: docs/CONVENTIONS.md's, plus ``extra_rotation_deg``."""


def downsample_record(record: dict, size: int | None) -> dict:
    """A record reduced to ``size x size`` by exact block averaging (module docstring)."""
    h = record["image"].shape[0]
    if size is None or size == h:
        return record
    k = block_factor(h, size)
    out = dict(record)
    out["image_float"] = block_average_uint8(record["image"], int(size))
    out["mask"] = 2 * block_sums(record["mask"], int(size)) >= k * k
    out["K"] = downsample_intrinsics(record["K"], k).astype(np.float32)
    out["joints2d"] = downsample_pixels(record["joints2d"], k).astype(np.float32)
    out["image"] = None
    return out


def record_to_sample(record: dict, size: int | None = None) -> dict:
    """Convert a numpy record (``image (H, W, 3) uint8``) to the torch sample dict."""
    rec = downsample_record(record, size)
    if rec.get("image") is not None:
        image = rec["image"].astype(np.float32) / np.float32(255.0)
    else:
        image = rec["image_float"]
    sample = {
        "image": torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1))),
        "mask": torch.from_numpy(np.ascontiguousarray(rec["mask"], dtype=bool)),
    }
    for key in ("vertices", "vertices_cam", "joints3d", "joints2d", "K", "root"):
        sample[key] = torch.from_numpy(np.ascontiguousarray(rec[key], dtype=np.float32))
    sample["rotation_deg"] = float(rec["rotation_deg"])
    sample["index"] = int(rec["index"])
    sample["extra_rotation_deg"] = float(rec.get("extra_rotation_deg", 0.0))
    return sample
