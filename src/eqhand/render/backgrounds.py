"""Procedural backgrounds: flat, smooth noise and texture, as functions of the image plane.

A background is a function ``b(x, y) -> RGB`` of the pixel offset from the image centre measured
in half-image units (``x = (u - c) / (S / 2)``, y down), evaluated at the pixel centres. Being a
function of the plane, it rotates with the scene: :meth:`Background.rotated` returns
``b_theta(p) = b(R_theta^{-1} p)``, so that an image whose content is rotated counter-clockwise
by ``theta`` shows the background rotated the same way. At multiples of 90 degrees the rotated
coordinates are the same floating-point numbers on the permuted grid, so
``render(scene.rotated(90 k)) == rot90(render(scene), k)`` holds for the background too, exactly.

Kinds (``KINDS``): ``flat`` (one colour), ``noise`` (a sum of 12 random low-frequency cosines per
channel around a base colour), ``texture`` (a random grating / checker pattern of two colours with
a slight noise modulation).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .optical_axis import _exact_cos_sin

KINDS = ("flat", "noise", "texture")


@dataclass(frozen=True)
class Background:
    """A procedural background (see the module docstring). ``params`` holds the kind's numbers."""

    kind: str
    params: dict = field(default_factory=dict)
    angle_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown background kind {self.kind!r}: expected one of {KINDS}")

    def rotated(self, theta_deg: float) -> "Background":
        """The background of the scene rotated so that the image turns CCW by ``theta_deg``."""
        return Background(self.kind, self.params, self.angle_deg + float(theta_deg))

    def render(self, size: int) -> np.ndarray:
        """The background image ``(size, size, 3)`` float64 in [0, 1]."""
        c = (size - 1) / 2.0
        half = size / 2.0
        g = (np.arange(size, dtype=np.float64) - c) / half
        y, x = np.meshgrid(g, g, indexing="ij")
        # b_theta(p) = b(R^-1 p): the offset rotated clockwise on screen by theta
        cs, sn = _exact_cos_sin(self.angle_deg)
        xs = cs * x - sn * y
        ys = sn * x + cs * y
        return np.clip(_evaluate(self.kind, self.params, xs, ys), 0.0, 1.0)


def _evaluate(kind: str, p: dict, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    if kind == "flat":
        out = np.empty(x.shape + (3,))
        out[...] = p["colour"]
        return out
    if kind == "noise":
        out = np.empty(x.shape + (3,))
        for ch in range(3):
            acc = np.full(x.shape, p["colour"][ch])
            for (fx, fy, ph, amp) in p["waves"][ch]:
                acc = acc + amp * np.cos(fx * x + fy * y + ph)
            out[..., ch] = acc
        return out
    # texture
    fx1, fy1, fx2, fy2, ph1, ph2, sharp = p["grating"]
    s = np.sin(fx1 * x + fy1 * y + ph1) * np.sin(fx2 * x + fy2 * y + ph2)
    t = 0.5 + 0.5 * np.tanh(sharp * s)
    mod = np.zeros(x.shape)
    for (fx, fy, ph, amp) in p["waves"]:
        mod = mod + amp * np.cos(fx * x + fy * y + ph)
    a, b = np.asarray(p["colour_a"]), np.asarray(p["colour_b"])
    return (a + (b - a) * t[..., None]) * (1.0 + mod[..., None])


def _waves(rng: np.random.Generator, n: int, max_freq: float, amp: float) -> list:
    out = []
    for _ in range(n):
        f = rng.uniform(0.5, max_freq)
        phi = rng.uniform(0, 2 * np.pi)
        out.append((float(f * np.cos(phi)), float(f * np.sin(phi)), float(rng.uniform(0, 2 * np.pi)),
                    float(rng.uniform(0.2, 1.0) * amp)))
    return out


def sample_background(rng: np.random.Generator, kinds: tuple[str, ...] = KINDS,
                      probabilities: tuple[float, ...] | None = None) -> Background:
    """Draw a background: kind uniformly from ``kinds`` (or by ``probabilities``), then its colours.

    Colours are uniform in RGB with a value in [0.1, 0.9]; noise waves have frequencies up to 6
    (cycles across the half image / 2 pi) and texture gratings up to 25.
    """
    for k in kinds:
        if k not in KINDS:
            raise ValueError(f"unknown background kind {k!r}: expected one of {KINDS}")
    kind = kinds[int(rng.choice(len(kinds), p=probabilities))]
    base = rng.uniform(0.1, 0.9, size=3)
    if kind == "flat":
        return Background("flat", {"colour": tuple(float(v) for v in base)})
    if kind == "noise":
        waves = [_waves(rng, 12, 6.0, 0.06) for _ in range(3)]
        return Background("noise", {"colour": tuple(float(v) for v in base), "waves": waves})
    colour_b = np.clip(base + rng.uniform(-0.4, 0.4, size=3), 0.05, 0.95)
    f1, f2 = rng.uniform(3.0, 25.0, size=2)
    a1 = rng.uniform(0, np.pi)
    a2 = a1 + rng.uniform(0.3, np.pi - 0.3)
    grating = (float(f1 * np.cos(a1)), float(f1 * np.sin(a1)), float(f2 * np.cos(a2)), float(f2 * np.sin(a2)),
               float(rng.uniform(0, 2 * np.pi)), float(rng.uniform(0, 2 * np.pi)), float(rng.uniform(1.0, 8.0)))
    return Background("texture", {"colour_a": tuple(float(v) for v in base), "colour_b": tuple(float(v) for v in colour_b),
                                  "grating": grating, "waves": _waves(rng, 6, 4.0, 0.05)})
