"""A forearm for the hand (not part of the 954-vertex hand mesh or its labels): a closed tapered tube.

In the hand frame (mm, wrist at the origin, fingers along ``-y``, palm toward ``-z``) the forearm
runs from just inside the wrist along ``+y``: ``rings`` elliptical rings of ``segments`` vertices
from ``y = -8`` to ``y = length``, half-axes growing from ``(rx, rz)`` at the wrist to ``1.2 (rx, rz)``,
closed by a centre vertex at each end; outward winding (positive signed volume), so back-face
culling keeps it. :func:`forearm_albedo` paints skin up to ``sleeve_from_mm`` and a sleeve colour
after it (``None``: a bare arm). Rendering it with the hand makes crops show an arm and a sleeve
leaving the frame, as real crops do.
"""

from __future__ import annotations

import numpy as np

__all__ = ["forearm_mesh", "forearm_albedo"]


def forearm_mesh(rx: float = 28.0, rz: float = 20.0, length: float = 260.0, rings: int = 10,
                 segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (rings * segments + 2, 3), faces (F, 3))`` of the forearm tube (module docstring)."""
    ys = np.linspace(-8.0, length, rings)
    grow = 1.0 + 0.2 * (ys - ys[0]) / (ys[-1] - ys[0])
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    v = [np.stack([rx * g * ring[:, 0], np.full(segments, y), rz * g * ring[:, 1]], axis=1) for y, g in zip(ys, grow)]
    verts = np.concatenate(v + [np.array([[0.0, ys[0], 0.0], [0.0, ys[-1], 0.0]])])
    faces = []
    for r in range(rings - 1):
        for k in range(segments):
            a0, a1 = r * segments + k, r * segments + (k + 1) % segments
            b0, b1 = a0 + segments, a1 + segments
            faces += [[a0, a1, b1], [a0, b1, b0]]
    c0, c1 = rings * segments, rings * segments + 1
    last = (rings - 1) * segments
    for k in range(segments):
        faces.append([c0, (k + 1) % segments, k])
        faces.append([c1, last + k, last + (k + 1) % segments])
    f = np.array(faces, dtype=np.int64)
    # orient outward: flip every face if the signed volume is negative
    p0, p1, p2 = verts[f[:, 0]], verts[f[:, 1]], verts[f[:, 2]]
    if np.einsum("ij,ij->i", p0, np.cross(p1, p2)).sum() < 0:
        f = f[:, [0, 2, 1]]
    return verts, f


def forearm_albedo(vertices: np.ndarray, skin: np.ndarray, sleeve: np.ndarray | None,
                   sleeve_from_mm: float | None) -> np.ndarray:
    """Per-vertex colours: ``skin`` up to ``y = sleeve_from_mm`` (hand frame), ``sleeve`` beyond it."""
    out = np.tile(np.asarray(skin, dtype=np.float64), (len(vertices), 1))
    if sleeve is not None and sleeve_from_mm is not None:
        out[vertices[:, 1] >= sleeve_from_mm] = np.asarray(sleeve, dtype=np.float64)
    return out
