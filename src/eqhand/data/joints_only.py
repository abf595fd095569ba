r"""A dataset's samples as joint-annotated photos: the mesh removed, the joints kept.

``JointsOnly(base)[i]`` is ``base[i]`` with ``has_mesh = False``, ``vertices`` / ``vertices_cam``
NaN and an all-False ``mask``, exactly what :class:`eqhand.data.realworld.RealWorldDataset` yields
for Ge et al.'s set as shipped (images, intrinsics, 21 joints, no meshes). The image, the joints
and every other key are ``base[i]``'s, unchanged; ``is_left`` is carried over, or set from the
joints' chirality when the base has no flag (the on-disk synthetic format stores none).

It is the real-photo protocol's stand-in on synthetic data (the proxy of docs/TRAINING.md): fine
tuning on ``JointsOnly(train)`` sees what fine tuning on the 500 real photos sees, and a mesh
metric computed on it by mistake is NaN, never a number.
"""

from __future__ import annotations

from typing import Any

import torch
from torch.utils.data import Dataset

from ..hand.handedness import is_left_of

__all__ = ["JointsOnly"]


class JointsOnly(Dataset):
    """``base`` without its meshes (module docstring)."""

    def __init__(self, base: Dataset) -> None:
        self.base = base

    def __len__(self) -> int:
        return len(self.base)  # type: ignore[arg-type]

    def __getitem__(self, i: int) -> dict[str, Any]:
        s = dict(self.base[i])
        if "joints3d" not in s:
            raise KeyError(f"JointsOnly: sample {i} has no 'joints3d'; a joints-only sample must carry its joints")
        s["is_left"] = is_left_of(s)
        for key in ("vertices", "vertices_cam"):
            if key in s:
                s[key] = torch.full_like(torch.as_tensor(s[key]), float("nan"))
        if "mask" in s:
            s["mask"] = torch.zeros_like(torch.as_tensor(s["mask"]))
        s["has_mesh"] = False
        return s
