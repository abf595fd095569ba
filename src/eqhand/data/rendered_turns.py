r"""One synthetic hand drawn at any angle about the optical axis: an input that is exact at every angle.

``turning_hand(size)`` returns ``render(theta) -> (1, 3, size, size)`` float64 in [0, 1]: the
validation hand ``index`` of the synthetic generator (:func:`eqhand.data.synthetic.upright_scene`
of ``sample_rng(seed, split, index)``) with its mesh, lights and background turned by
``Rz(-theta)`` about the optical axis (docs/CONVENTIONS.md: counter-clockwise on screen), then
rasterised. Nothing is interpolated, so

.. math::  \mathrm{render}(\theta) = g_\theta \cdot \mathrm{render}(0) \quad \text{for every angle,}

exactly at the multiples of 90 degrees (pixel permutations) and as the continuous scene's own
rotation at every other angle. For an equivariant hand-mesh model ``M`` the identity to check is
``M(render(theta)) = M(render(0)) Rz(-theta)^T`` (:func:`eqhand.data.rotated.rz_camera`); the residual at 45 degrees is the model's own
discretisation error, with no harness error on either side. ``theta`` is in degrees, or an
eqcheck group element (``.radians``); ``None`` is 0. Renders are cached per angle.

**How it differs from its two siblings.** :mod:`eqhand.data.rotated` and
:mod:`eqhand.data.rotated45` turn the samples of **a dataset** (quarter turns exactly; 45-degree
multiples by interpolating one image); this module turns **the scene** of one synthetic hand and
renders it again, so every angle is exact but only the generator's hands can be turned. It is an
input for :func:`eqcheck.inputs.check_rendered`, not a dataset.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np
import torch

from eqhand.data.synthetic import SynthConfig, sample_rng, upright_scene
from eqhand.render import render
from eqhand.errors import UsageError

__all__ = ["turning_hand"]


def turning_hand(size: int, *, index: int = 0, seed: int = 0, split: str = "val",
                 supersample: int = 2) -> Callable[[Any], torch.Tensor]:
    """``render(theta) -> (1, 3, size, size)``: hand ``index`` of ``split`` drawn turned by ``theta`` (module doc)."""
    if not isinstance(size, int) or isinstance(size, bool) or size < 8:
        raise UsageError(f"size must be an int >= 8 (pixels), got {size!r}")
    cfg = SynthConfig(size=size, supersample=supersample)
    scene = upright_scene(sample_rng(seed, split, index), cfg).scene
    cam = cfg.camera()
    cache: dict[float, torch.Tensor] = {}

    def draw(theta: Any = None) -> torch.Tensor:
        deg = 0.0 if theta is None else (math.degrees(theta.radians) if hasattr(theta, "radians") else float(theta))
        key = round(deg, 9) % 360.0  # 90.0, not 89.99999999999999
        if key not in cache:
            img = render(scene.rotated(key), cam, supersample=supersample).image
            cache[key] = torch.from_numpy(np.ascontiguousarray(img.transpose(2, 0, 1)))[None]
        return cache[key].clone()

    return draw
