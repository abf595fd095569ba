r"""Rotated views of a dataset: every sample turned by ``k * 90`` degrees about the camera axis.

The law (docs/CONVENTIONS.md; its one home is :mod:`eqhand.render.optical_axis`): an image turned
counter-clockwise on screen by ``theta`` shows the camera-frame points ``p Rz(-theta)^T``. For
``theta = 90 k`` both sides are exact: ``torch.rot90`` permutes pixels, and ``Rz(-90 k)`` permutes
coordinates with sign changes (this needs the principal point at the image centre, as the
synthetic data and the re-centred real crops have).

**How it differs from its two siblings.** Three modules turn hands about the optical axis:

* this one turns **any dataset's** samples by **quarter turns only** (``val_rot90/180/270``):
  exact on both sides, nothing re-rendered or interpolated;
* :mod:`eqhand.data.rotated45` turns any dataset's samples by the **eight multiples of 45
  degrees**: the odd ones interpolate **one** image (for data that cannot be re-rendered: real
  photos), so the 45-degree resampling is its one approximation;
* :mod:`eqhand.data.rendered_turns` **re-renders one synthetic hand** at **any angle** (the scene
  turned, then rasterised): exact at every angle, but only for the generator's hands, one at a time
  (an eqcheck input, not a dataset).
"""

from __future__ import annotations

from typing import Any

import torch
from torch.utils.data import Dataset

from ..render.optical_axis import rotate_points, rz_deg

__all__ = ["Rotated90", "rz_camera"]


def rz_camera(theta_deg: float, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """``Rz(-theta)``: the camera-frame rotation matching a CCW image rotation by ``theta`` (exact at 90k)."""
    return torch.as_tensor(rz_deg(-theta_deg), dtype=dtype)


class Rotated90(Dataset):
    """``base`` with every sample rotated by ``k * 90`` degrees CCW about the camera axis (exact).

    Rotates ``image`` (and ``mask``) with ``torch.rot90(., k, dims=(-2, -1))`` and the point sets
    ``vertices``, ``vertices_cam``, ``joints3d``, ``root`` by ``Rz(-k 90deg)``; ``rotation_deg`` grows by
    ``90 k``. Other keys are passed through (2D joints are dropped: they would need the image size).
    """

    POINT_KEYS = ("vertices", "vertices_cam", "joints3d", "root")

    def __init__(self, base: Dataset, k: int) -> None:
        self.base = base
        self.k = int(k) % 4

    def __len__(self) -> int:
        return len(self.base)  # type: ignore[arg-type]

    def __getitem__(self, i: int) -> dict[str, Any]:
        s = dict(self.base[i])
        for key in ("image", "mask"):
            if key in s:
                s[key] = torch.rot90(torch.as_tensor(s[key]), self.k, dims=(-2, -1))
        for key in self.POINT_KEYS:
            if key in s:
                v = torch.as_tensor(s[key])
                s[key] = torch.from_numpy(rotate_points(v.detach().cpu().numpy(), 90.0 * self.k)).to(v.device)
        s.pop("joints2d", None)
        if "rotation_deg" in s:
            s["rotation_deg"] = float(s["rotation_deg"]) + 90.0 * self.k
        return s
