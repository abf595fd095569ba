"""Named synthetic worlds: the default one, and ``realcrops``, closer to real hand crops.

A world is a set of distributions on top of the generator (:mod:`eqhand.data.synthetic`). The
``default`` world draws nothing here (its datasets are byte-identical to before worlds existed).
``realcrops`` draws, from the hand's own stream ``SeedSequence([seed, family, index, 2])`` (so
that the rest of the hand is unchanged), each knob imitating a measured property of real crops
(docs/DATA.md gives the numbers):

* **camera**: focal length ``U(440, 600)`` px at 256 px (Ge et al.'s re-centred crops: about
  521 px; the default world's 37-degree field of view is 384 px); with the same fill of the
  frame this puts the hand at the real crops' depths (about 437 mm against 346);
* **skeleton**: ``palm_length ~ U(0.85, 0.93)``: the knuckles (MCPs) 6-14 mm closer to the wrist,
  as in Ge et al.'s joint definition;
* **forearm** (probability 0.85): a tapered tube from the wrist (:mod:`eqhand.render.forearm`),
  bare (30 %) or in a sleeve starting 20-160 mm from the wrist, of a random colour;
* **skin and light**: skin tone scaled by ``U(0.75, 1.15)`` per channel-group and hue-jittered;
  ambient ``x U(0.6, 1.4)``, key light ``x U(0.7, 1.35)``;
* **sensor**: Gaussian blur ``sigma ~ U(0, 1.2)`` px (at 256 px), Gaussian noise
  ``sigma ~ U(0.004, 0.03)``, JPEG at quality ``U(55, 95)``;
* **backgrounds**: ``clutter`` (gradients, shelves, boxes) twice as often as ``noise`` / ``texture``.

Rotated copies stay exact: ``val_rot90/180/270`` are quarter turns of the finished ``val`` pixels.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from ..errors import UsageError

__all__ = ["WORLDS", "WorldDraw", "draw_world", "apply_sensor", "world_rng"]

WORLDS = ("default", "realcrops")
REALCROPS_BACKGROUNDS = ("noise", "texture", "clutter", "clutter")


@dataclass(frozen=True)
class WorldDraw:
    """What the ``realcrops`` world drew for one hand (module docstring)."""

    focal_256: float
    palm_length: float
    forearm: bool
    sleeve_from_mm: float | None
    sleeve_colour: tuple[float, float, float]
    tone_scale: tuple[float, float, float]
    ambient_scale: float
    key_scale: float
    blur_sigma_256: float
    noise_sigma: float
    jpeg_quality: int
    noise_seed: int


def world_rng(seed: int, family: int, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(family), int(index), 2]))


def draw_world(world: str, seed: int, family: int, index: int) -> WorldDraw | None:
    """The world's draws for hand ``index`` (None for the default world)."""
    if world == "default":
        return None
    if world != "realcrops":
        raise UsageError(f"unknown synthetic world {world!r}: expected one of {WORLDS}")
    r = world_rng(seed, family, index)
    forearm = bool(r.uniform() < 0.85)
    sleeve = bool(r.uniform() < 0.7)
    g = r.uniform(0.75, 1.15)
    return WorldDraw(
        focal_256=float(r.uniform(440.0, 600.0)),
        palm_length=float(r.uniform(0.85, 0.93)),
        forearm=forearm,
        sleeve_from_mm=float(r.uniform(20.0, 160.0)) if sleeve else None,
        sleeve_colour=tuple(float(v) for v in r.uniform(0.05, 0.9, size=3)),
        tone_scale=tuple(float(g * v) for v in r.uniform(0.94, 1.06, size=3)),
        ambient_scale=float(r.uniform(0.6, 1.4)),
        key_scale=float(r.uniform(0.7, 1.35)),
        blur_sigma_256=float(r.uniform(0.0, 1.2)),
        noise_sigma=float(r.uniform(0.004, 0.03)),
        jpeg_quality=int(r.integers(55, 96)),
        noise_seed=int(r.integers(0, 2**31)),
    )


def apply_sensor(image: np.ndarray, draw: WorldDraw | None) -> np.ndarray:
    """``image (H, W, 3)`` float in [0, 1] -> uint8 through blur, noise and JPEG (``draw`` None: rounding only)."""
    if draw is None:
        return np.round(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)
    from PIL import Image  # PIL: heavy import, only for the realcrops world
    from scipy.ndimage import gaussian_filter

    size = image.shape[0]
    sigma = draw.blur_sigma_256 * size / 256.0
    x = gaussian_filter(image, sigma=(sigma, sigma, 0), mode="nearest") if sigma > 0.05 else image
    noise = np.random.default_rng(draw.noise_seed).normal(0.0, draw.noise_sigma, size=x.shape)
    u8 = np.round(np.clip(x + noise, 0.0, 1.0) * 255.0).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(u8, mode="RGB").save(buf, format="JPEG", quality=draw.jpeg_quality)
    buf.seek(0)
    with Image.open(buf) as im:
        return np.asarray(im.convert("RGB")).copy()
