"""Procedural backgrounds: flat, smooth noise and texture, as functions of the image plane.

A background is a function ``b(x, y) -> RGB`` of the pixel offset from the image centre measured
in half-image units (``x = (u - c) / (S / 2)``, y down), evaluated at the pixel centres. Being a
function of the plane, it rotates with the scene: :meth:`Background.rotated` returns
``b_theta(p) = b(R_theta^{-1} p)``, so that an image whose content is rotated counter-clockwise
by ``theta`` shows the background rotated the same way. At multiples of 90 degrees the rotated
coordinates are the same floating-point numbers on the permuted grid, so
``render(scene.rotated(90 k)) == rot90(render(scene), k)`` holds for the background too, exactly.

Kinds (``KINDS``): ``flat`` (one colour), ``noise`` (a base colour plus three random colour
directions, each modulated by a sum of 4 random low-frequency cosines), ``texture`` (a random grating / checker pattern of two colours with
a slight noise modulation). The waves are smooth cosine-like functions built from basic
arithmetic (:func:`_wave`), never ``numpy.cos``: see its docstring for why.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .optical_axis import exact_cos_sin
from ..errors import UsageError

KINDS = ("flat", "noise", "texture")
EXTRA_KINDS = ("clutter",)
"""Kinds outside the default world's draw (``SynthConfig.background_kinds`` may name them)."""
ALL_KINDS = KINDS + EXTRA_KINDS


@dataclass(frozen=True)
class Background:
    """A procedural background (see the module docstring). ``params`` holds the kind's numbers."""

    kind: str
    params: dict = field(default_factory=dict)
    rotation: tuple[float, float] = (1.0, 0.0)  # (cos, sin) of the accumulated rotation
    mirror: bool = False  # b(p) = b0(R^-1 F p) with F = diag(-1, 1) (x -> -x) when set

    def __post_init__(self) -> None:
        if self.kind not in ALL_KINDS:
            raise UsageError(f"unknown background kind {self.kind!r}: expected one of {ALL_KINDS}")

    @property
    def angle_deg(self) -> float:
        return float(np.degrees(np.arctan2(self.rotation[1], self.rotation[0])))

    def rotated(self, theta_deg: float) -> "Background":
        """The background of the scene rotated so that the image turns CCW by ``theta_deg``.

        Rotations compose as (cos, sin) pairs, exactly for 90-degree steps:
        ``b.rotated(a).rotated(90)`` is the exact quarter turn of ``b.rotated(a)``.
        """
        c, s = self.rotation
        cb, sb = exact_cos_sin(theta_deg)
        if self.mirror:  # F R_theta^-1 = R_theta F: a mirrored background turns the other way
            sb = -sb
        if sb == 0.0:
            new = (c * cb, s * cb)
        elif cb == 0.0:
            new = (-s * sb, c * sb)
        else:
            new = (c * cb - s * sb, s * cb + c * sb)
        return Background(self.kind, self.params, (float(new[0]), float(new[1])), self.mirror)

    def mirrored(self) -> "Background":
        """The background of the mirrored scene (image flipped left-right): ``b'(x, y) = b(-x, y)``.

        Exact: with ``b(p) = b0(R^-1 F^m p)``, ``b(F p) = b0(R^-1 F^(m+1) p)``; the pixel offsets
        ``x`` of a centred grid are exactly negated by the flip.
        """
        return Background(self.kind, self.params, self.rotation, not self.mirror)

    def render(self, size: int, where: np.ndarray | None = None) -> np.ndarray:
        """The background image ``(size, size, 3)`` float64 in [0, 1].

        ``where (size, size) bool`` limits the evaluation to those pixels (others are 0); each
        pixel's value does not depend on which others are evaluated.
        """
        c = (size - 1) / 2.0
        half = size / 2.0
        g = (np.arange(size, dtype=np.float64) - c) / half
        y, x = np.meshgrid(g, g, indexing="ij")
        out = np.zeros((size, size, 3))
        if where is not None:
            x, y = x[where], y[where]
        if self.mirror:
            x = -x
        # b_theta(p) = b(R^-1 p): the offset rotated clockwise on screen by theta
        cs, sn = self.rotation
        xs = cs * x - sn * y
        ys = sn * x + cs * y
        values = np.clip(_evaluate(self.kind, self.params, xs, ys), 0.0, 1.0)
        if where is None:
            return values
        out[where] = values
        return out


def _wave(t: np.ndarray) -> np.ndarray:
    """A smooth cosine-like wave of period 1 (1 at t = 0, -1 at t = 1/2), from +, -, *, floor only.

    numpy's transcendental functions may round differently in the vectorised and the scalar
    remainder loop, so ``cos`` of the same number can differ by an ulp depending on where it sits
    in the array; basic arithmetic is correctly rounded everywhere, which keeps the background
    bit-exact under 90-degree rotations.
    """
    r = t - np.floor(t + 0.5)
    tri = 2.0 * np.abs(r)
    return 1.0 - 2.0 * (tri * tri * (3.0 - 2.0 * tri))


def _softstep(x: np.ndarray) -> np.ndarray:
    """A sigmoid from 0 to 1 built from basic arithmetic: ``0.5 + 0.5 x / (1 + |x|)``."""
    return 0.5 + 0.5 * x / (1.0 + np.abs(x))


_TWO_PI = 2.0 * np.pi


def _evaluate(kind: str, p: dict, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    if kind == "flat":
        out = np.empty(x.shape + (3,))
        out[...] = p["colour"]
        return out
    if kind == "noise":
        out = np.empty(x.shape + (3,))
        out[...] = p["colour"]
        for waves, colour in zip(p["waves"], p["mix"]):
            g = np.zeros(x.shape)
            for (fx, fy, ph, amp) in waves:
                g = g + amp * _wave((fx * x + fy * y + ph) / _TWO_PI)
            out += g[..., None] * np.asarray(colour)
        return out
    if kind == "clutter":
        return _clutter(p, x, y)
    # texture
    fx1, fy1, fx2, fy2, ph1, ph2, sharp = p["grating"]
    s = _wave((fx1 * x + fy1 * y + ph1) / _TWO_PI - 0.25) * _wave((fx2 * x + fy2 * y + ph2) / _TWO_PI - 0.25)
    t = _softstep(sharp * s)
    mod = np.zeros(x.shape)
    for (fx, fy, ph, amp) in p["waves"]:
        mod = mod + amp * _wave((fx * x + fy * y + ph) / _TWO_PI)
    a, b = np.asarray(p["colour_a"]), np.asarray(p["colour_b"])
    return (a + (b - a) * t[..., None]) * (1.0 + mod[..., None])


def _clutter(p: dict, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A room-like scene: a two-colour gradient, shelf bands along one direction, boxes painted in order."""
    gx, gy = p["gradient"]
    c0, c1 = np.asarray(p["colour_a"]), np.asarray(p["colour_b"])
    out = c0 + (c1 - c0) * _softstep(3.0 * (gx * x + gy * y))[..., None]
    dx, dy, freq, ph, sharp = p["shelves"]
    band = _softstep(sharp * (_wave(freq * (dx * x + dy * y) + ph) - 0.6))
    out = out + (np.asarray(p["shelf_colour"]) - out) * band[..., None]
    for (cx, cy, hw, hh, r, g, b) in p["boxes"]:
        inside = _softstep(40.0 * (hw - np.abs(x - cx))) * _softstep(40.0 * (hh - np.abs(y - cy)))
        out = out + (np.array([r, g, b]) - out) * inside[..., None]
    mod = np.zeros(x.shape)
    for (fx, fy, ph2, amp) in p["waves"]:
        mod = mod + amp * _wave((fx * x + fy * y + ph2) / _TWO_PI)
    return out * (1.0 + mod[..., None])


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
        if k not in ALL_KINDS:
            raise UsageError(f"unknown background kind {k!r}: expected one of {ALL_KINDS}")
    kind = kinds[int(rng.choice(len(kinds), p=probabilities))]
    base = rng.uniform(0.1, 0.9, size=3)
    if kind == "clutter":
        return _sample_clutter(rng, base)
    if kind == "flat":
        return Background("flat", {"colour": tuple(float(v) for v in base)})
    if kind == "noise":
        waves = [_waves(rng, 4, 6.0, 0.12) for _ in range(3)]
        mix = [tuple(float(v) for v in rng.uniform(-1.0, 1.0, size=3)) for _ in range(3)]
        return Background("noise", {"colour": tuple(float(v) for v in base), "waves": waves, "mix": mix})
    colour_b = np.clip(base + rng.uniform(-0.4, 0.4, size=3), 0.05, 0.95)
    f1, f2 = rng.uniform(3.0, 25.0, size=2)
    a1 = rng.uniform(0, np.pi)
    a2 = a1 + rng.uniform(0.3, np.pi - 0.3)
    grating = (float(f1 * np.cos(a1)), float(f1 * np.sin(a1)), float(f2 * np.cos(a2)), float(f2 * np.sin(a2)),
               float(rng.uniform(0, 2 * np.pi)), float(rng.uniform(0, 2 * np.pi)), float(rng.uniform(2.0, 12.0)))
    return Background("texture", {"colour_a": tuple(float(v) for v in base), "colour_b": tuple(float(v) for v in colour_b),
                                  "grating": grating, "waves": _waves(rng, 3, 4.0, 0.06)})


def _sample_clutter(rng: np.random.Generator, base: np.ndarray) -> Background:
    """``clutter``: gradient wall colours, shelves (2-6 bands across the half image), 4-9 boxes."""
    a = rng.uniform(0, 2 * np.pi)
    shelf_dir = rng.uniform(-0.3, 0.3) + (np.pi / 2 if rng.uniform() < 0.5 else 0.0)
    boxes = []
    for _ in range(int(rng.integers(4, 10))):
        cx, cy = rng.uniform(-1.1, 1.1, size=2)
        hw, hh = rng.uniform(0.05, 0.35, size=2)
        boxes.append(tuple(float(v) for v in (cx, cy, hw, hh, *rng.uniform(0.05, 0.95, size=3))))
    params = {"colour_a": tuple(float(v) for v in base),
              "colour_b": tuple(float(v) for v in np.clip(base + rng.uniform(-0.35, 0.35, size=3), 0.05, 0.95)),
              "gradient": (float(np.cos(a)), float(np.sin(a))),
              "shelves": (float(np.cos(shelf_dir)), float(np.sin(shelf_dir)), float(rng.uniform(1.0, 3.0)),
                          float(rng.uniform(0, 1)), float(rng.uniform(8.0, 30.0))),
              "shelf_colour": tuple(float(v) for v in rng.uniform(0.15, 0.7, size=3)),
              "boxes": boxes, "waves": _waves(rng, 4, 12.0, 0.05)}
    for key in ("colour_a", "colour_b", "shelf_colour"):
        params[key] = _muted(params[key])
    params["boxes"] = [(*b[:4], *_muted(b[4:])) for b in boxes]
    return Background("clutter", params)


def _muted(colour) -> tuple[float, ...]:
    """Halfway to its own grey: indoor clutter is less saturated than a uniform RGB draw."""
    c = np.asarray(colour, dtype=np.float64)
    return tuple(float(v) for v in 0.5 * c + 0.5 * c.mean())
