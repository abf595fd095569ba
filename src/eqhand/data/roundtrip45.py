r"""The photo's round trip through a 45-degree rotation and back: the interpolation's own cost.

``RoundTrip45(base)[i]`` is ``base[i]`` with its image turned by +45 degrees and back by -45
(bilinear both ways, ``fill`` outside the source, as :class:`eqhand.data.rotated45.Rotated45`
turns the odd multiples), and every 3D quantity unchanged: the hand is upright again, only
resampled twice and with the corners outside the turned square lost.

How it splits the 45-degree cost of a model ``f`` on photos (docs/TRAINING.md): with ``E_0`` the
error on ``base``, ``E_rt`` on the round trip and ``E_45`` on the odd multiples of 45 degrees of
``Rotated45(base)``,

.. math:: E_{45} - E_0 = \underbrace{(E_{rt} - E_0)}_{\text{input interpolation}}
                       + \underbrace{(E_{45} - E_{rt})}_{\text{the model}} .

``E_rt - E_0`` is what the lost detail and corners cost a model that sees the hand upright; an
exactly C8-equivariant map ``f`` would give ``E_45 = E_rt`` if the pixel grid turned exactly, so
``E_45 - E_rt`` is the model's share. The round trip resamples twice where the 45-degree view
resamples once, so the first term is an upper bound of the interpolation's share (on synthetic
data, where re-rendered 45-degree views exist, the two can be compared: docs/TRAINING.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from ..render.optical_axis import rotate_image

__all__ = ["RoundTrip45", "round_trip_45"]


def round_trip_45(image: np.ndarray, fill: float = 0.0) -> np.ndarray:
    """``(C, H, W)`` float image turned by +45 degrees and back (bilinear), clipped to [0, 1]."""
    there = rotate_image(np.asarray(image, dtype=np.float64), 45.0, fill=fill)
    return np.clip(rotate_image(there, -45.0, fill=fill), 0.0, 1.0)


class RoundTrip45(Dataset):
    """``base`` with every image through the 45-degree round trip (module docstring)."""

    def __init__(self, base: Dataset, fill: float = 0.0) -> None:
        self.base = base
        self.fill = float(fill)

    def __len__(self) -> int:
        return len(self.base)  # type: ignore[arg-type]

    def __getitem__(self, i: int) -> dict[str, Any]:
        s = dict(self.base[i])
        img = torch.as_tensor(s["image"])
        s["image"] = torch.from_numpy(round_trip_45(img.numpy(), self.fill)).to(img.dtype)
        s["extra_rotation_deg"] = 0.0
        return s
