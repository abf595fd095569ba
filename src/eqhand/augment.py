r"""Training-time image augmentation: photometric jitter and crop scale / translation jitter.

For a batch ``x (B, 3, H, W)`` in [0, 1] and per-sample draws from a seeded ``torch.Generator``:

* **geometric** (``scale``, ``translate``): the crop is zoomed about its centre by
  ``s ~ U(1 - scale, 1 + scale)`` and shifted by ``t``, uniform in the disc of radius
  ``translate`` (a fraction of the half image), by ``grid_sample`` (bilinear, border padding).
  The root-relative 3D targets are left as they are: the model is taught that the hand's apparent
  size and position in the crop say nothing about its root-relative shape, which holds for a
  camera far from the hand (weak perspective; Ge et al.'s crops are cut around the hand by a
  detector box, so their scale and centre vary in just this way).
* **photometric** (``brightness``, ``contrast``, ``saturation``, ``colour``, ``noise``): ``x`` times
  ``U(1 - b, 1 + b)``; contrast about the image's mean grey by ``U(1 - c, 1 + c)``; saturation by
  blending with the grey image, ``U(1 - s, 1 + s)``; a per-channel gain ``U(1 - k, 1 + k)`` (white
  balance); additive Gaussian noise of standard deviation ``U(0, noise)``; clipped to [0, 1].

Identities (tested): every strength 0 returns ``x`` itself (:attr:`Augment.active` is False); the
distribution of the geometric jitter is invariant under rotations about the image centre (an
isotropic zoom and a shift uniform in a disc), so it does not favour any orientation and keeps the
EMLP's training distribution as rotation-symmetric as the data (no rotation augmentation is added:
the paper's baselines get none, and the EMLP needs none). The draws depend only on the generator,
so a run seeded from ``(seed, epoch)`` is reproduced by ``--resume``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F

from eqhand.errors import UsageError

__all__ = ["Augment", "augment_images", "epoch_generator"]

_GREY = (0.299, 0.587, 0.114)


@dataclass(frozen=True)
class Augment:
    """Strengths of each jitter (0 = off); see the module docstring for what each one draws."""

    brightness: float = 0.0
    contrast: float = 0.0
    saturation: float = 0.0
    colour: float = 0.0
    noise: float = 0.0
    scale: float = 0.0
    translate: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0.0 <= v < 1.0:
                raise UsageError(f"augment.{f.name} must be a number in [0, 1), got {v!r}",
                                 fix=f"e.g. --set 'augment={{\"{f.name}\": 0.1}}'")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> Augment:
        """The settings of a ``TrainConfig.augment`` dict; unknown keys are refused with the known ones."""
        d = dict(d or {})
        known = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise UsageError(f"unknown augment settings {bad}", expected=f"keys among {sorted(known)}",
                             fix="e.g. --set 'augment={\"brightness\": 0.2, \"scale\": 0.1}'")
        return cls(**d)

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name) for f in dataclasses.fields(self))

    @property
    def geometric(self) -> bool:
        return bool(self.scale or self.translate)


def epoch_generator(seed: int, epoch: int) -> torch.Generator:
    """The augmentation stream of one epoch (independent of the sampler's and the model's streams)."""
    return torch.Generator().manual_seed((int(seed) * 1_000_033 + int(epoch) * 7_919 + 17) % 2**63)


def _uniform(gen: torch.Generator, n: int, half_width: float) -> torch.Tensor:
    return 1.0 + half_width * (2.0 * torch.rand(n, generator=gen, dtype=torch.float64) - 1.0)


def _geometric(x: torch.Tensor, aug: Augment, gen: torch.Generator) -> torch.Tensor:
    b = x.shape[0]
    s = _uniform(gen, b, aug.scale)
    r = aug.translate * torch.sqrt(torch.rand(b, generator=gen, dtype=torch.float64))
    phi = 2.0 * torch.pi * torch.rand(b, generator=gen, dtype=torch.float64)
    theta = torch.zeros(b, 2, 3, dtype=torch.float64)
    # output pixel p samples the input at p / s - t: a zoom by s about the centre, then a shift by t
    theta[:, 0, 0] = theta[:, 1, 1] = 1.0 / s
    theta[:, 0, 2], theta[:, 1, 2] = -r * torch.cos(phi), -r * torch.sin(phi)
    grid = F.affine_grid(theta.to(x.dtype).to(x.device), list(x.shape), align_corners=False)
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)


def _photometric(x: torch.Tensor, aug: Augment, gen: torch.Generator) -> torch.Tensor:
    b = x.shape[0]

    def per_sample(v: torch.Tensor) -> torch.Tensor:
        return v.to(x.dtype).to(x.device).reshape(b, *([1] * (x.ndim - 1)))

    grey_w = torch.tensor(_GREY, dtype=x.dtype, device=x.device).reshape(1, 3, 1, 1)
    if aug.brightness:
        x = x * per_sample(_uniform(gen, b, aug.brightness))
    if aug.contrast:
        mean = (x * grey_w).sum(1, keepdim=True).mean(dim=(-2, -1), keepdim=True)
        x = (x - mean) * per_sample(_uniform(gen, b, aug.contrast)) + mean
    if aug.saturation:
        grey = (x * grey_w).sum(1, keepdim=True)
        x = grey + (x - grey) * per_sample(_uniform(gen, b, aug.saturation))
    if aug.colour:
        gain = 1.0 + aug.colour * (2.0 * torch.rand(b, 3, generator=gen, dtype=torch.float64) - 1.0)
        x = x * gain.to(x.dtype).to(x.device)[:, :, None, None]
    if aug.noise:
        sigma = aug.noise * torch.rand(b, generator=gen, dtype=torch.float64)
        eps = torch.randn(tuple(x.shape), generator=gen, dtype=torch.float32).to(x.dtype).to(x.device)
        x = x + per_sample(sigma) * eps
    return x.clamp(0.0, 1.0)


def augment_images(images: torch.Tensor, aug: Augment | Mapping[str, Any] | None,
                   gen: torch.Generator) -> torch.Tensor:
    """``images (B, 3, H, W)`` in [0, 1] jittered by ``aug`` with draws from ``gen`` (module docstring).

    Returns ``images`` itself when ``aug`` is off (no draw is made then, so the stream is untouched).
    """
    aug = aug if isinstance(aug, Augment) else Augment.from_dict(aug)
    if not aug.active:
        return images
    if images.ndim != 4 or images.shape[1] != 3:
        raise ValueError(f"augment_images: expected images (B, 3, H, W), got {tuple(images.shape)}")
    x = images
    if aug.geometric:
        x = _geometric(x, aug, gen)
    return _photometric(x, aug, gen)
