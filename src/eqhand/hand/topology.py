"""The template hand's mesh topology: which vertex ids form which rings, and the faces.

One closed, consistently wound, genus-0 triangle surface from tubes (see
:mod:`eqhand.hand.template` for the shape): ``V = 20 * palm_rings + 32 * finger_rings +
8 * thumb_rings + 14`` vertices and ``F = 2 V - 4`` faces (Euler characteristic 2);
:func:`counts` gives the ring counts of a vertex count (954: the paper's, rings (11, 18, 18)),
:func:`build_topology` the ids and faces, :func:`orient` makes the winding consistent.

>>> t = build_topology(*counts(954))
>>> t.n_vertices, t.faces.shape
(954, (1904, 3))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .skeleton import FINGERS
from ..errors import UsageError

__all__ = ["DEFAULT_N_VERTICES", "RING", "PALM_RING", "PORT_FIRST_RING", "Topology", "counts",
           "build_topology", "orient"]

DEFAULT_N_VERTICES = 954
RING = 8  # vertices per finger ring
PALM_RING = 20  # vertices per palm ring
PORT_FIRST_RING = 2  # the thumb port spans palm rings 2..4 on the radial side


def counts(n_vertices: int) -> tuple[int, int, int]:
    """(palm_rings, finger_rings, thumb_rings) for a vertex count."""
    if n_vertices == DEFAULT_N_VERTICES:
        return 11, 18, 18
    palm_rings = 11 if (n_vertices - 234) % 8 == 0 else 12
    rest = n_vertices - 14 - 20 * palm_rings
    if n_vertices % 4 != 2 or rest < 40 * 6:
        raise UsageError(
            f"template(n_vertices={n_vertices}) is not available: the tube construction gives "
            "V = 20*palm_rings + 32*finger_rings + 8*thumb_rings + 14, so V must be 2 mod 4 and at "
            f"least {14 + 220 + 240}; 954 is the paper's count"
        )
    finger_rings = rest // 40
    thumb_rings = (rest - 32 * finger_rings) // 8
    return palm_rings, finger_rings, thumb_rings


@dataclass(frozen=True)
class Topology:
    faces: np.ndarray
    palm_rings: list  # list of arrays of 20 ids (-1 where removed)
    web: np.ndarray  # 3 ids
    cap: np.ndarray  # 7 ids
    tubes: dict  # finger -> list of ring id arrays (ring 0 = base ring), plus cap centre id
    tips: dict
    port: np.ndarray  # 8 ids of the thumb port boundary (palm vertices)
    n_vertices: int


def build_topology(palm_rings: int, finger_rings: int, thumb_rings: int) -> Topology:
    next_id = [0]

    def new(n: int) -> np.ndarray:
        ids = np.arange(next_id[0], next_id[0] + n)
        next_id[0] += n
        return ids

    p0 = PORT_FIRST_RING
    rings = []
    for r in range(palm_rings):
        ring = np.full(PALM_RING, -1)
        keep = np.ones(PALM_RING, bool)
        if r == p0 + 1:
            keep[9] = False  # the radial side vertex in the middle of the thumb port
        ring[keep] = new(int(keep.sum()))
        rings.append(ring)
    web = new(3)
    cap = new(7)
    quads: list[tuple[int, int, int, int]] = []
    for r in range(palm_rings - 1):
        for p in range(PALM_RING):
            if r in (p0, p0 + 1) and p in (8, 9):
                continue  # the thumb port
            q = (p + 1) % PALM_RING
            quads.append((rings[r][p], rings[r][q], rings[r + 1][q], rings[r + 1][p]))
    # Wrist cap: b_i at p=i, f_i at p=18-i, s0 at p=19, s8 at p=9; interior row m_1..m_7.
    bottom = rings[0]
    m = [bottom[19]] + list(cap) + [bottom[9]]
    for i in range(8):
        quads.append((bottom[i], bottom[i + 1], m[i + 1], m[i]))
        quads.append((m[i], m[i + 1], bottom[18 - (i + 1)], bottom[18 - i]))
    top = rings[-1]

    def b(i):
        return top[i]

    def f(i):
        return top[18 - i]

    def s(i):
        return {0: top[19], 8: top[9], 2: web[0], 4: web[1], 6: web[2]}[i]

    tubes, tips = {}, {}
    port = np.array(
        [rings[p0][8], rings[p0 + 1][8], rings[p0 + 2][8], rings[p0 + 2][9],
         rings[p0 + 2][10], rings[p0 + 1][10], rings[p0][10], rings[p0][9]]
    )
    column = {"little": 0, "ring": 1, "middle": 2, "index": 3}
    for finger in FINGERS:
        if finger == "thumb":
            base = port
            n = thumb_rings
        else:
            k = column[finger]
            base = np.array([b(2 * k), b(2 * k + 1), b(2 * k + 2), s(2 * k + 2),
                             f(2 * k + 2), f(2 * k + 1), f(2 * k), s(2 * k)])
            n = finger_rings
        tubes[finger] = [base]
    # allocate tube vertices in skeleton order (thumb, index, middle, ring, little)
    for finger in FINGERS:
        n = thumb_rings if finger == "thumb" else finger_rings
        ring_list = tubes[finger]
        for _ in range(n):
            ring_list.append(new(RING))
        tips[finger] = int(new(1)[0])
        for i in range(n):
            a, c = ring_list[i], ring_list[i + 1]
            for k in range(RING):
                kk = (k + 1) % RING
                quads.append((a[k], a[kk], c[kk], c[k]))
        last, centre = ring_list[-1], tips[finger]
        for k in (0, 2, 4, 6):
            quads.append((last[k], last[k + 1], last[(k + 2) % RING], centre))
    q = np.array(quads, dtype=np.int64)
    faces = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], axis=0)
    faces = orient(faces, next_id[0])
    return Topology(faces, rings, web, cap, tubes, tips, port, next_id[0])


def orient(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Make the winding consistent (breadth-first over shared edges); raises if non-manifold."""
    faces = faces.copy()
    edge_faces: dict[tuple[int, int], list[int]] = {}
    for fi, tri in enumerate(faces):
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            edge_faces.setdefault((min(a, b), max(a, b)), []).append(fi)
    bad = [e for e, fs in edge_faces.items() if len(fs) != 2]
    if bad:
        raise RuntimeError(f"template construction is not a closed manifold: {len(bad)} edges, e.g. {bad[:3]}")
    seen = np.zeros(len(faces), bool)
    seen[0] = True
    queue = [0]
    while queue:
        fi = queue.pop()
        tri = faces[fi]
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            for fj in edge_faces[(min(a, b), max(a, b))]:
                if fj == fi or seen[fj]:
                    continue
                t2 = list(faces[fj])
                # consistent iff the neighbour traverses the shared edge as (b, a)
                directed = {(t2[0], t2[1]), (t2[1], t2[2]), (t2[2], t2[0])}
                if (a, b) in directed:
                    faces[fj] = faces[fj][[0, 2, 1]]
                seen[fj] = True
                queue.append(fj)
    if not seen.all():
        raise RuntimeError("template construction has more than one connected component")
    return faces
