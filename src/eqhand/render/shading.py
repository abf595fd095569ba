"""Lambertian shading, skin tones and lighting variation.

The colour of a visible surface point with albedo ``a`` and unit normal ``n`` is

.. math:: I = a \\odot \\Big(k_a + \\sum_l k_l \\, c_l \\max(0, n \\cdot d_l)\\Big),

with ambient ``k_a``, directional lights ``d_l`` (unit vectors in the camera frame pointing from
the surface toward the light), intensities ``k_l`` and light colours ``c_l``. Lights are part of
the scene: :meth:`Lighting.rotated` turns them with the scene about the optical axis (or use
lights on the optical axis, ``d = (0, 0, -1)``, which are symmetric). ``n . d`` is evaluated as
``(n_x d_x + n_y d_y) + n_z d_z`` so that the 90-degree maps keep it bit-identical.

Skin tones: :data:`SKIN_TONES` spans light to dark skin (sRGB in [0, 1]); :func:`skin_albedo`
gives per-vertex albedo with palmar skin lighter and pinker and pinkish-white nails.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .optical_axis import rotate_directions
from ..errors import UsageError

SKIN_TONES: np.ndarray = np.array(
    [
        [0.96, 0.80, 0.69],
        [0.92, 0.74, 0.62],
        [0.87, 0.67, 0.53],
        [0.78, 0.58, 0.45],
        [0.67, 0.48, 0.36],
        [0.55, 0.38, 0.27],
        [0.43, 0.29, 0.21],
        [0.33, 0.22, 0.16],
    ]
)
"""Eight reference skin albedos, light to dark."""


@dataclass(frozen=True)
class Lighting:
    """Ambient term plus directional lights (camera frame; see the module docstring)."""

    ambient: float
    directions: np.ndarray  # (L, 3) unit vectors toward the lights
    intensities: np.ndarray  # (L,)
    colours: np.ndarray  # (L, 3)

    def __post_init__(self) -> None:
        d = np.asarray(self.directions, dtype=np.float64).reshape(-1, 3)
        n = np.linalg.norm(d, axis=1)
        if np.any(np.abs(n - 1) > 1e-6):
            raise UsageError(f"light directions must be unit vectors, got norms {n}")
        object.__setattr__(self, "directions", d)
        object.__setattr__(self, "intensities", np.asarray(self.intensities, dtype=np.float64).reshape(-1))
        object.__setattr__(self, "colours", np.asarray(self.colours, dtype=np.float64).reshape(-1, 3))
        if not (len(self.intensities) == len(self.colours) == len(d)):
            raise UsageError("Lighting needs as many intensities and colours as directions")

    @classmethod
    def frontal(cls, ambient: float = 0.35, intensity: float = 0.75) -> "Lighting":
        """One white light on the optical axis (symmetric about it)."""
        return cls(ambient, np.array([[0.0, 0.0, -1.0]]), np.array([intensity]), np.ones((1, 3)))

    def rotated(self, theta_deg: float) -> "Lighting":
        """The lights after rotating the scene so that the image turns CCW by ``theta_deg``."""
        return Lighting(self.ambient, rotate_directions(self.directions, theta_deg), self.intensities, self.colours)

    def mirrored(self) -> "Lighting":
        """The lights of the mirrored scene: directions ``d -> M d`` (``x -> -x``)."""
        d = self.directions.copy()
        d[:, 0] = -d[:, 0]
        return Lighting(self.ambient, d, self.intensities, self.colours)


def sample_lighting(rng: np.random.Generator) -> Lighting:
    """A key light from the camera's side (within 50 degrees of the optical axis) and a fill light.

    ambient ~ U(0.2, 0.4); key intensity ~ U(0.55, 0.85), colour slightly warm or cool; fill ~
    U(0.1, 0.3) from a uniformly random direction on the camera-facing hemisphere.
    """
    def cone(max_deg: float) -> np.ndarray:
        ct = rng.uniform(np.cos(np.radians(max_deg)), 1.0)
        st = np.sqrt(1 - ct * ct)
        phi = rng.uniform(0, 2 * np.pi)
        return np.array([st * np.cos(phi), st * np.sin(phi), -ct])

    key, fill = cone(50.0), cone(89.0)
    warm = rng.uniform(-0.08, 0.08)
    colours = np.array([[1.0 + warm, 1.0, 1.0 - warm], [1.0, 1.0, 1.0]])
    return Lighting(
        ambient=float(rng.uniform(0.2, 0.4)),
        directions=np.stack([key, fill]),
        intensities=np.array([rng.uniform(0.55, 0.85), rng.uniform(0.1, 0.3)]),
        colours=colours,
    )


def sample_skin_tone(rng: np.random.Generator) -> np.ndarray:
    """A skin albedo: a random blend of two neighbouring :data:`SKIN_TONES` with a small jitter."""
    x = rng.uniform(0, len(SKIN_TONES) - 1)
    i = min(int(x), len(SKIN_TONES) - 2)
    t = x - i
    tone = (1 - t) * SKIN_TONES[i] + t * SKIN_TONES[i + 1]
    return np.clip(tone * rng.uniform(0.95, 1.05, size=3), 0.0, 1.0)


def skin_albedo(regions: np.ndarray, tone: np.ndarray) -> np.ndarray:
    """Per-vertex albedo ``(V, 3)`` from region labels (0 dorsal, 1 palmar, 2 nail) and a tone."""
    tone = np.asarray(tone, dtype=np.float64)
    palmar = np.clip(tone * np.array([1.06, 1.0, 1.0]) + np.array([0.04, 0.02, 0.02]), 0, 1)
    nail = np.clip(0.55 * tone + 0.45 * np.array([0.95, 0.82, 0.80]), 0, 1)
    table = np.stack([tone, palmar, nail])
    return table[np.asarray(regions)]


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``(V, 3)`` of a mesh (outward for outward-wound faces).

    The cross product and the accumulation are written component by component in a fixed order,
    so rotating the vertices by a 90-degree multiple about z rotates the normals exactly.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    e1, e2 = b - a, c - a
    n = np.stack(
        [
            e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1],
            e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2],
            e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0],
        ],
        axis=1,
    )
    acc = np.zeros_like(v)
    for k in range(3):
        np.add.at(acc, f[:, k], n)
    return normalise(acc)


def normalise(n: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis (zero vectors stay zero)."""
    norm = np.sqrt(n[..., 0] * n[..., 0] + n[..., 1] * n[..., 1] + n[..., 2] * n[..., 2])
    norm = np.where(norm > 0, norm, 1.0)
    return n / norm[..., None]


def lambertian(normals: np.ndarray, albedo: np.ndarray, lighting: Lighting) -> np.ndarray:
    """Shade ``(..., 3)`` unit normals with ``(..., 3)`` albedo; returns ``(..., 3)`` clipped to [0, 1]."""
    light = np.zeros(normals.shape[:-1] + (3,), dtype=np.float64)
    light += lighting.ambient
    for d, k, col in zip(lighting.directions, lighting.intensities, lighting.colours):
        dot = normals[..., 0] * d[0] + normals[..., 1] * d[1] + normals[..., 2] * d[2]
        light += (k * np.maximum(dot, 0.0))[..., None] * col
    return np.clip(albedo * light, 0.0, 1.0)
