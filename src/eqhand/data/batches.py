"""Batches: a list of sample dicts -> the stacked tensors training and evaluation need.

``collate(samples)["image"][i] == samples[i]["image"]`` and likewise for ``vertices``: stacking
keeps the order and the values (float32), and fails with an error naming the key or the shapes
when samples do not fit together.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import torch
from .errors import DataError

__all__ = ["collate"]


def collate(samples: Sequence[Mapping[str, Any]]) -> dict[str, torch.Tensor]:
    """Stack the keys training and evaluation need: ``image (B,3,H,W)``, ``vertices (B,954,3)``, ``index``."""
    try:
        images = torch.stack([torch.as_tensor(s["image"], dtype=torch.float32) for s in samples])
        verts = torch.stack([torch.as_tensor(s["vertices"], dtype=torch.float32) for s in samples])
    except KeyError as exc:
        raise KeyError(f"a dataset sample has no {exc} key; samples must be dicts with 'image' (3,H,W) and "
                       f"'vertices' (954,3) (docs/CONVENTIONS.md)") from None
    except RuntimeError as exc:
        raise DataError(f"samples of one batch have different shapes ({exc}); all images must be the same "
                         f"size (3, H, H) and all meshes (954, 3)") from None
    out = {"image": images, "vertices": verts}
    if all("index" in s for s in samples):
        out["index"] = torch.as_tensor([int(s["index"]) for s in samples])
    for key in ("rotation_deg", "extra_rotation_deg"):
        if all(key in s for s in samples):
            out[key] = torch.as_tensor([float(s[key]) for s in samples], dtype=torch.float64)
    if all("joints3d" in s for s in samples):  # (B, 21, 3) mm, root-relative: joint metrics and losses
        out["joints3d"] = torch.stack([torch.as_tensor(s["joints3d"], dtype=torch.float32) for s in samples])
    for key in ("is_left", "has_mesh"):  # handedness; False for joints-only data (vertices are NaN there)
        if all(key in s for s in samples):
            out[key] = torch.as_tensor([bool(s[key]) for s in samples], dtype=torch.bool)
    return out
