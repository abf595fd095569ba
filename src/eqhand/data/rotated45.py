r"""The 45-degree set of a dataset without re-renders (real photos): ``8 n`` samples at ``45 k``.

Sample ``8 i + k`` is sample ``i`` turned counter-clockwise by ``45 k`` degrees about the optical
axis: points by ``Rz(-45 k)`` (docs/CONVENTIONS.md), the image resampled. As in the synthetic
``val_rot45`` split, even ``k`` are exact quarter turns (``torch.rot90``) of sample ``i``, and odd
``k`` are exact quarter turns of **one** interpolated 45-degree image (bilinear, ``fill`` outside
the source; :func:`eqhand.render.rotate_image`), so an exactly C4-equivariant model gives equal
errors at 45, 135, 225 and 315 degrees and the 45-degree interpolation is the only approximation.
This needs the principal point at the image centre (re-centred crops). The mask is rotated by
nearest neighbour. ``extra_rotation_deg`` is ``45 k`` (per-angle evaluation).

**How it differs from its two siblings.** :mod:`eqhand.data.rotated` turns a dataset by quarter
turns only, exactly (``val_rot90/180/270``); this module adds the odd multiples of 45 degrees by
interpolating one image per sample, for data that cannot be re-rendered; and
:mod:`eqhand.data.rendered_turns` re-renders one synthetic hand at any angle, exact at every angle
(an input for eqcheck, not a dataset). The synthetic ``val_rot45`` split is re-rendered by the
generator instead; this is its stand-in for real photos.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from ..render.optical_axis import rotate_image, rotate_points

__all__ = ["Rotated45"]

_POINT_KEYS = ("vertices", "vertices_cam", "joints3d", "root")


class Rotated45(Dataset):
    """``base`` at the eight multiples of 45 degrees (module docstring)."""

    def __init__(self, base: Dataset, fill: float = 0.0) -> None:
        self.base = base
        self.fill = float(fill)

    def __len__(self) -> int:
        return 8 * len(self.base)  # type: ignore[arg-type]

    def _turned45(self, s: dict[str, Any]) -> dict[str, Any]:
        s = dict(s)
        img = torch.as_tensor(s["image"])
        s["image"] = torch.from_numpy(np.clip(rotate_image(img.numpy(), 45.0, fill=self.fill), 0, 1)).to(img.dtype)
        if "mask" in s:
            s["mask"] = torch.from_numpy(rotate_image(torch.as_tensor(s["mask"]).numpy().astype(np.float64), 45.0,
                                                      order=0) > 0.5)
        for key in _POINT_KEYS:
            if key in s:
                v = torch.as_tensor(s[key])
                s[key] = torch.from_numpy(rotate_points(v.numpy(), 45.0)).to(v.dtype)
        return s

    def __getitem__(self, j: int) -> dict[str, Any]:
        if not -len(self) <= j < len(self):
            raise IndexError(f"sample {j} out of range for {len(self)} samples (8 angles x {len(self.base)})")
        i, k = divmod(j % len(self), 8)
        s = dict(self.base[i])
        if k % 2:
            s = self._turned45(s)
        q = k // 2
        for key in ("image", "mask"):
            if key in s:
                s[key] = torch.rot90(torch.as_tensor(s[key]), q, dims=(-2, -1))
        for key in _POINT_KEYS:
            if key in s:
                v = torch.as_tensor(s[key])
                s[key] = torch.from_numpy(rotate_points(v.numpy(), 90.0 * q)).to(v.dtype)
        s.pop("joints2d", None)
        s["rotation_deg"] = float(s.get("rotation_deg", 0.0)) + 45.0 * k
        s["extra_rotation_deg"] = 45.0 * k
        return s
