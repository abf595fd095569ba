"""A z-buffer triangle rasteriser in numpy (no OpenGL), exact under 90-degree grid rotations.

For every pixel centre ``q`` it finds the nearest triangle whose projection contains ``q`` and the
perspective-correct barycentric coordinates of ``q`` in it. All geometry is computed in **centred**
pixel coordinates ``(f x / z + (c_x - C), f y / z + (c_y - C))`` around the grid centre
``C = (S - 1) / 2``, where the pixel centres ``j - C`` form a set that is symmetric under
negation. Each pixel's result depends only on the values computed for that pixel and on the
triangle (never on traversal order), and the edge functions are written so that the 90-degree
maps ``(x, y) -> (y, -x)`` and ``(x, y) -> (-x, -y)`` leave them bit-identical. Hence, with a
centred principal point and ``fx = fy``,

.. math:: \\mathrm{raster}(V R_z(-k \\cdot 90^\\circ)^T) = \\mathrm{rot90}(\\mathrm{raster}(V), k)

holds exactly, bit for bit (the rotation test in tests/eqhand/render checks it).

Shapes: ``vertices (V, 3)`` camera frame, ``faces (F, 3)`` int, ``K (3, 3)``; the result
:class:`Fragments` holds ``face (H, W)`` (-1 on the background), ``bary (H, W, 3)``,
``depth (H, W)`` (``inf`` on the background) and ``mask (H, W)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Fragments:
    """Per-pixel rasterisation result (see the module docstring)."""

    face: np.ndarray
    bary: np.ndarray
    depth: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        return self.face >= 0

    def interpolate(self, attributes: np.ndarray, faces: np.ndarray, fill: float = 0.0) -> np.ndarray:
        """Interpolate per-vertex ``attributes (V, C)`` to ``(H, W, C)`` (``fill`` off the mesh).

        Evaluated as ``b0 a0 + b1 a1 + b2 a2`` per channel, in that order, so permuting or negating
        the channels of the attributes permutes or negates the result exactly.
        """
        attributes = np.asarray(attributes, dtype=np.float64)
        h, w = self.face.shape
        out = np.full((h, w, attributes.shape[1]), fill, dtype=np.float64)
        m = self.mask
        tri = np.asarray(faces)[self.face[m]]
        b = self.bary[m]
        a0, a1, a2 = attributes[tri[:, 0]], attributes[tri[:, 1]], attributes[tri[:, 2]]
        out[m] = b[:, 0:1] * a0 + b[:, 1:2] * a1 + b[:, 2:3] * a2
        return out


def _edge(ax, ay, bx, by, qx, qy):
    # det([q - a], [b - a]); written so that (x, y) -> (y, -x) leaves it bit-identical
    return (qx - ax) * (by - ay) - (qy - ay) * (bx - ax)


def rasterize(vertices: np.ndarray, faces: np.ndarray, K: np.ndarray, size: int | tuple[int, int],
              near: float = 1.0, cull_back: bool = False) -> Fragments:
    """Rasterise a triangle mesh seen by a pinhole camera ``K`` into an image of ``size``.

    Triangles with a vertex closer than ``near`` (mm) are skipped. With ``cull_back`` only the
    triangles that face the camera (counter-clockwise around their outward normal, i.e.
    ``n . v0 < 0``) are drawn, which halves the work for a closed, outward-wound mesh; otherwise
    both windings are drawn and the z-buffer keeps the nearest. Ties in depth go to the lower face
    index.
    """
    h, w = (size, size) if np.isscalar(size) else (int(size[0]), int(size[1]))
    v = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    K = np.asarray(K, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (V, 3), got {v.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (F, 3), got {faces.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("vertices contain NaN or inf")
    cgx, cgy = (w - 1) / 2.0, (h - 1) / 2.0
    z = v[:, 2]
    px = (K[0, 0] * v[:, 0]) / z + (K[0, 2] - cgx)
    py = (K[1, 1] * v[:, 1]) / z + (K[1, 2] - cgy)
    if K[0, 1] != 0.0:
        px = px + (K[0, 1] * v[:, 1]) / z

    face_ok = np.all(z[faces] >= near, axis=1)
    fidx = np.nonzero(face_ok)[0]
    tri = faces[fidx]
    tx, ty = px[tri], py[tri]
    if cull_back:
        # screen-space area > 0 <=> the triangle faces the camera (n . v0 < 0)
        front = _edge(tx[:, 0], ty[:, 0], tx[:, 1], ty[:, 1], tx[:, 2], ty[:, 2]) > 0
        fidx, tri, tx, ty = fidx[front], tri[front], tx[front], ty[front]
    # pixel j can be inside only if min <= j - c <= max: j in [ceil(min + c), floor(max + c)]
    # (exact: if j - c == min then min + c == j in floating point)
    j0 = np.maximum(np.ceil(tx.min(axis=1) + cgx), 0).astype(np.int64)
    j1 = np.minimum(np.floor(tx.max(axis=1) + cgx), w - 1).astype(np.int64)
    i0 = np.maximum(np.ceil(ty.min(axis=1) + cgy), 0).astype(np.int64)
    i1 = np.minimum(np.floor(ty.max(axis=1) + cgy), h - 1).astype(np.int64)
    bw, bh = j1 - j0 + 1, i1 - i0 + 1
    counts = np.where((bw > 0) & (bh > 0), bw * bh, 0)
    total = int(counts.sum())

    face_map = np.full((h, w), -1, dtype=np.int64)
    bary_map = np.zeros((h, w, 3), dtype=np.float64)
    depth_map = np.full((h, w), np.inf, dtype=np.float64)
    if total == 0:
        return Fragments(face_map, bary_map, depth_map)

    t = np.repeat(np.arange(len(fidx)), counts)
    start = np.repeat(np.cumsum(counts) - counts, counts)
    k = np.arange(total) - start
    col = j0[t] + k % bw[t]
    row = i0[t] + k // bw[t]
    qx = col.astype(np.float64) - cgx
    qy = row.astype(np.float64) - cgy
    x0, x1, x2 = tx[t, 0], tx[t, 1], tx[t, 2]
    y0, y1, y2 = ty[t, 0], ty[t, 1], ty[t, 2]
    e0 = _edge(x1, y1, x2, y2, qx, qy)
    e1 = _edge(x2, y2, x0, y0, qx, qy)
    e2 = _edge(x0, y0, x1, y1, qx, qy)
    area = _edge(x0, y0, x1, y1, x2, y2)
    inside = ((area > 0) & (e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((area < 0) & (e0 <= 0) & (e1 <= 0) & (e2 <= 0))
    t, row, col = t[inside], row[inside], col[inside]
    b0, b1, b2 = e0[inside] / area[inside], e1[inside] / area[inside], e2[inside] / area[inside]
    zt = z[tri[t]]
    w0, w1, w2 = b0 / zt[:, 0], b1 / zt[:, 1], b2 / zt[:, 2]
    inv_z = w0 + w1 + w2
    depth = 1.0 / inv_z
    pix = row * w + col
    gface = fidx[t]
    order = np.lexsort((gface, depth, pix))
    pix_sorted = pix[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = pix_sorted[1:] != pix_sorted[:-1]
    sel = order[first]
    flat_face = face_map.reshape(-1)
    flat_bary = bary_map.reshape(-1, 3)
    flat_depth = depth_map.reshape(-1)
    p = pix[sel]
    flat_face[p] = gface[sel]
    flat_depth[p] = depth[sel]
    flat_bary[p, 0] = w0[sel] / inv_z[sel]
    flat_bary[p, 1] = w1[sel] / inv_z[sel]
    flat_bary[p, 2] = w2[sel] / inv_z[sel]
    return Fragments(face_map, bary_map, depth_map)
