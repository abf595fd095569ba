"""The template hand mesh: fixed topology and vertex order, 954 vertices by default.

**Construction.** One closed, consistently wound, genus-0 triangle surface built from tubes:

* the palm: ``palm_rings`` rings of 20 vertices from the wrist to the knuckle line, closed at the
  wrist by a cap with 7 interior vertices;
* four fingers (index..little), each a tube of 8-vertex rings that starts on the palm's top ring
  (neighbouring fingers share the vertices between them, with 3 web vertices in between), and
  ``finger_rings`` rings more up to a tip cap with one centre vertex;
* the thumb: a tube of ``thumb_rings`` 8-vertex rings that starts at a 2x2 port cut into the
  palm's radial side.

``V = 20 * palm_rings + 32 * finger_rings + 8 * thumb_rings + 14``; the default (11, 18, 18)
gives the paper's 954 vertices and ``F = 2 V - 4 = 1904`` faces (Euler characteristic 2).

**Vertex order** (fixed; :attr:`Template.parts` gives the ranges): palm rings from the wrist
upward (ring vertices: dorsal row from the little-finger side, radial side, palmar row back,
ulnar side), the web vertices, the wrist cap, then the thumb, index, middle, ring and little
tubes, each ring by ring from the base to the tip cap.

**Skinning.** ``weights (V, 21)``: columns are joints (the bone that starts at a joint moves with
that joint's frame; tip columns are zero). Palm vertices follow the wrist; ring vertices near a
joint blend the two bones with a smoothstep over a few millimetres.

Graph helpers for the losses and the GNN baseline: :meth:`Template.neighbours` (the 1-ring of each
vertex, for the Laplacian loss), :meth:`Template.adjacency` and :meth:`Template.laplacian`
(scipy sparse; ``dense=True`` for numpy), :meth:`Template.scaled_laplacian` (Chebyshev input
``2 L / lambda_max - I``) and :func:`topology_hash` (SHA-256 of the faces).

>>> t = template()
>>> t.n_vertices, t.faces.shape
(954, (1904, 3))
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass, field

import numpy as np

from .kinematics import RestSkeleton, rest_skeleton
from .shape import HandShape
from .skeleton import FINGERS, N_JOINTS, finger_chain
from .topology import DEFAULT_N_VERTICES, PALM_RING, RING, Topology, build_topology, counts

__all__ = ["DEFAULT_N_VERTICES", "REGION_DORSAL", "REGION_PALMAR", "REGION_NAIL", "Template", "template",
           "topology_hash"]


# Region labels (Template.regions) used by the shading for skin tone variation.
REGION_DORSAL, REGION_PALMAR, REGION_NAIL = 0, 1, 2

# Ring stations along a finger: (bone 0..2, fraction along the bone, radius factor).
_FINGER_STATIONS_18 = (
    [(0, t, 1.0) for t in (0.12, 0.3, 0.5, 0.7, 0.88)]
    + [(1, 0.0, 1.04)]
    + [(1, t, 1.0) for t in (0.22, 0.45, 0.68, 0.86)]
    + [(2, 0.0, 1.03)]
    + [(2, t, 1.0) for t in (0.2, 0.4, 0.58, 0.74, 0.86)]
    + [(2, 0.94, 0.8), (2, 0.985, 0.45)]
)
_THUMB_STATIONS_18 = (
    [(0, t, 1.0) for t in (0.3, 0.42, 0.54, 0.66, 0.8, 0.92)]
    + [(1, 0.0, 1.04)]
    + [(1, t, 1.0) for t in (0.2, 0.45, 0.7, 0.88)]
    + [(2, 0.0, 1.02)]
    + [(2, t, 1.0) for t in (0.2, 0.42, 0.62, 0.8)]
    + [(2, 0.92, 0.8), (2, 0.985, 0.45)]
)

# Finger half-widths / half-thicknesses (mm, 180 mm hand) at MCP, PIP, DIP and the tip.
_HALF_WIDTH = {
    "thumb": (14.0, 11.5, 10.5, 9.5),
    "index": (9.5, 8.8, 7.8, 7.2),
    "middle": (10.0, 9.2, 8.2, 7.5),
    "ring": (9.2, 8.5, 7.5, 6.9),
    "little": (8.0, 7.3, 6.6, 6.0),
}
_HALF_THICK = {
    "thumb": (12.0, 10.0, 9.0, 8.0),
    "index": (9.0, 8.3, 7.0, 6.2),
    "middle": (9.4, 8.6, 7.3, 6.5),
    "ring": (8.8, 8.0, 6.8, 6.0),
    "little": (7.6, 7.0, 6.0, 5.4),
}
_BLEND_MM = (8.0, 5.0, 4.0)  # skinning blend half-widths at the MCP (thumb CMC), PIP (MCP), DIP (IP)
_FINGER_ANGLES = np.radians([135.0, 90.0, 45.0, 0.0, -45.0, -90.0, -135.0, 180.0])


def _stations(n: int, thumb: bool) -> list[tuple[int, float, float]]:
    base = _THUMB_STATIONS_18 if thumb else _FINGER_STATIONS_18
    if n == 18:
        return list(base)
    # Resample the station profile to n rings, keeping the two dome rings at the end.
    body = base[:-2]
    pos = np.array([b + t for b, t, _ in body])
    rad = np.array([r for _, _, r in body])
    new = np.linspace(pos[0], pos[-1], n - 2)
    out = []
    for p in new:
        b = min(int(p), 2)
        out.append((b, float(p - b), float(np.interp(p, pos, rad))))
    return out + list(base[-2:])


def _smooth(x: float) -> float:
    x = min(max(float(x), 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def _superellipse(theta: np.ndarray, p: float = 2.4) -> np.ndarray:
    c, s = np.abs(np.cos(theta)), np.abs(np.sin(theta))
    return (c**p + s**p) ** (-1.0 / p)


@dataclass(frozen=True)
class Template:
    """The fixed-topology hand mesh (see the module docstring). Build with :func:`template`."""

    n_vertices: int
    faces: np.ndarray
    weights: np.ndarray
    regions: np.ndarray
    parts: dict
    counts: tuple[int, int, int]
    _topo: Topology = field(repr=False)
    _stations: dict = field(repr=False)

    # ------------------------------------------------------------------ geometry
    def rest_vertices(self, shape: HandShape | None = None, skeleton: RestSkeleton | None = None) -> np.ndarray:
        """Rest-pose vertices ``(V, 3)`` in mm (hand frame) for a shape."""
        skeleton = skeleton or rest_skeleton(shape or HandShape())
        return _positions(self, skeleton)

    # ------------------------------------------------------------------ graph
    def edges(self) -> np.ndarray:
        """Unique undirected edges ``(E, 2)`` with ``i < j``, sorted."""
        return _edges(self.faces)

    def neighbours(self) -> tuple[np.ndarray, ...]:
        """``neighbours()[i]``: sorted int64 array of the vertices sharing an edge with ``i``."""
        e = self.edges()
        nbrs: list[list[int]] = [[] for _ in range(self.n_vertices)]
        for a, b in e:
            nbrs[a].append(int(b))
            nbrs[b].append(int(a))
        return tuple(np.array(sorted(n), dtype=np.int64) for n in nbrs)

    def neighbour_index(self, pad: int = -1) -> tuple[np.ndarray, np.ndarray]:
        """Padded neighbour table ``(V, max_degree)`` (``pad`` where unused) and degrees ``(V,)``."""
        nb = self.neighbours()
        deg = np.array([len(n) for n in nb], dtype=np.int64)
        table = np.full((self.n_vertices, int(deg.max())), pad, dtype=np.int64)
        for i, n in enumerate(nb):
            table[i, : len(n)] = n
        return table, deg

    def adjacency(self, dense: bool = False):
        """Symmetric 0/1 adjacency ``(V, V)``: scipy.sparse CSR, or a numpy array if ``dense``."""
        import scipy.sparse as sp

        e = self.edges()
        n = self.n_vertices
        a = sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n))
        a = a.tocsr()
        return a.toarray() if dense else a

    def laplacian(self, normalized: bool = True, dense: bool = False):
        """Graph Laplacian: ``I - D^-1/2 A D^-1/2`` (normalised) or ``D - A``."""
        import scipy.sparse as sp

        a = self.adjacency()
        deg = np.asarray(a.sum(axis=1)).ravel()
        if normalized:
            d = sp.diags(1.0 / np.sqrt(deg))
            lap = sp.identity(self.n_vertices, format="csr") - d @ a @ d
        else:
            lap = sp.diags(deg) - a
        lap = sp.csr_matrix(lap)
        return lap.toarray() if dense else lap

    def scaled_laplacian(self, lmax: float | None = None, dense: bool = False):
        """Chebyshev-ready ``2 L / lambda_max - I`` of the normalised Laplacian (spectrum in [-1, 1]).

        ``lmax=None`` uses the exact largest eigenvalue (computed once, about 0.1 s).
        """
        import scipy.sparse as sp

        lap = self.laplacian(normalized=True)
        if lmax is None:
            lmax = float(np.linalg.eigvalsh(lap.toarray())[-1])
        out = sp.csr_matrix(2.0 / lmax * lap - sp.identity(self.n_vertices))
        return out.toarray() if dense else out

    def topology_hash(self) -> str:
        """SHA-256 hex digest of the vertex count and the faces (int64, little endian)."""
        return topology_hash(self.faces, self.n_vertices)


def topology_hash(faces: np.ndarray, n_vertices: int | None = None) -> str:
    """SHA-256 of ``n_vertices`` and ``faces (F, 3)`` as little-endian int64 (hex string)."""
    faces = np.ascontiguousarray(np.asarray(faces, dtype="<i8"))
    if n_vertices is None:
        n_vertices = int(faces.max()) + 1
    h = hashlib.sha256()
    h.update(np.int64(n_vertices).astype("<i8").tobytes())
    h.update(faces.tobytes())
    return h.hexdigest()


def _edges(faces: np.ndarray) -> np.ndarray:
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=0)
    e = np.sort(e, axis=1)
    return np.unique(e, axis=0)


# ---------------------------------------------------------------------- positions
def _palm_positions(tpl: Template, sk: RestSkeleton, out: np.ndarray) -> None:
    shape = sk.shape
    s = shape.scale
    topo = tpl._topo
    n_rings = len(topo.palm_rings)
    joints = sk.joints
    order = ["little", "ring", "middle", "index"]
    mcp = np.array([joints[finger_chain(f)[0]] for f in order])
    hw = np.array([_HALF_WIDTH[f][0] for f in order]) * s * shape.finger_width
    ht = np.array([_HALF_THICK[f][0] for f in order]) * s * shape.finger_width
    top_x = np.empty(9)
    top_y = np.empty(9)
    for k in range(4):
        top_x[2 * k + 1], top_y[2 * k + 1] = mcp[k, 0], mcp[k, 1]
    for k in range(1, 4):
        top_x[2 * k] = 0.5 * (mcp[k - 1, 0] + mcp[k, 0])
        top_y[2 * k] = 0.5 * (mcp[k - 1, 1] + mcp[k, 1])
    top_x[0], top_y[0] = mcp[0, 0] - hw[0], mcp[0, 1] + 3.0 * s
    top_x[8], top_y[8] = mcp[3, 0] + hw[3], mcp[3, 1] + 2.0 * s
    wrist_x = np.linspace(-27.0, 22.0, 9) * s * shape.palm_width
    wrist_y = 6.0 * s
    top_b = np.empty(9)
    for k in range(4):
        top_b[2 * k + 1] = ht[k]
    for k in range(1, 4):
        top_b[2 * k] = 0.8 * 0.5 * (ht[k - 1] + ht[k])
    top_b[0], top_b[8] = 0.8 * ht[0], 0.8 * ht[3]
    for r, ring in enumerate(topo.palm_rings):
        t = r / (n_rings - 1)
        e = _smooth(t) * 0.35 + t * 0.65
        x = (1 - e) * wrist_x + e * top_x
        bulge = 1.0 + 0.1 * np.sin(np.pi * t) ** 2
        xc = 0.5 * (x[0] + x[8])
        x = xc + (x - xc) * bulge
        y = (1 - t) * wrist_y + t * top_y
        half_h = (0.5 * (36.0 * (1 - t) + 27.0 * t)) * s * shape.palm_thickness
        xn = (x - xc) / (0.5 * (x[8] - x[0]))
        zb = half_h * (1.0 - 0.3 * xn**2)
        zf = -half_h * (1.0 - 0.35 * xn**2)
        if r == n_rings - 1:
            zb, zf = top_b.copy(), -top_b.copy()
        side = 0.3 * half_h if r < n_rings - 1 else 0.5 * hw.min()
        pos = np.zeros((PALM_RING, 3))
        pos[0:9] = np.stack([x, y, zb], axis=1)
        pos[9] = (x[8] + side, y[8], 0.5 * (zb[8] + zf[8]))
        for i in range(9):
            pos[18 - i] = (x[i], y[i], zf[i])
        pos[19] = (x[0] - side, y[0], 0.5 * (zb[0] + zf[0]))
        keep = ring >= 0
        out[ring[keep]] = pos[keep]
        if r == 0:
            for i, vid in enumerate(topo.cap, start=1):
                out[vid] = (x[i], wrist_y + 5.0 * s * (1 - xn[i] ** 2), 0.0)
    for k, vid in zip((2, 4, 6), topo.web):
        out[vid] = (top_x[k], top_y[k] - 4.0 * s, -0.2 * top_b[k])


def _tube_positions(tpl: Template, sk: RestSkeleton, finger: str, out: np.ndarray) -> None:
    shape = sk.shape
    s = shape.scale * shape.finger_width
    chain = finger_chain(finger)
    joints = sk.joints
    rings = tpl._topo.tubes[finger]
    stations = tpl._stations[finger]
    hw = np.array(_HALF_WIDTH[finger]) * s
    ht = np.array(_HALF_THICK[finger]) * s
    if finger == "thumb":
        # ring vertex k sits at the angle of port vertex k around the thumb axis (no twist)
        port = out[tpl._topo.port]
        r0 = sk.frames[chain[0], :3, :3]
        rel = port - port.mean(axis=0)
        angles = np.arctan2(rel @ r0[:, 2], rel @ r0[:, 0])
    else:
        angles = _FINGER_ANGLES
    for (bone, t, rad), ring in zip(stations, rings[1:]):
        a, b = joints[chain[bone]], joints[chain[bone + 1]]
        centre = a + t * (b - a)
        rot = sk.frames[chain[bone], :3, :3]
        width = (1 - t) * hw[bone] + t * hw[bone + 1]
        thick = (1 - t) * ht[bone] + t * ht[bone + 1]
        r = _superellipse(angles) * rad
        pos = centre + (width * r * np.cos(angles))[:, None] * rot[:, 0] + (thick * r * np.sin(angles))[:, None] * rot[:, 2]
        if finger == "thumb" and bone == 0 and t < 0.5:
            # loft from the port toward the thumb's own cross-section
            lam = _smooth((t - 0.2) / 0.34)
            pos = (1 - lam) * (0.5 * (port + pos)) + lam * pos
        out[ring] = pos
    out[tpl._topo.tips[finger]] = joints[chain[3]]


def _positions(tpl: Template, sk: RestSkeleton) -> np.ndarray:
    out = np.zeros((tpl.n_vertices, 3))
    _palm_positions(tpl, sk, out)
    for finger in FINGERS:
        _tube_positions(tpl, sk, finger, out)
    return out


# ---------------------------------------------------------------------- weights, regions
def _weights_and_regions(topo: Topology, stations: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    sk = rest_skeleton(HandShape())
    w = np.zeros((topo.n_vertices, N_JOINTS))
    regions = np.full(topo.n_vertices, REGION_DORSAL, dtype=np.int64)
    # palm: wrist frame; palmar row
    for ring in topo.palm_rings:
        ids = ring[ring >= 0]
        w[ids, 0] = 1.0
        palmar = ring[10:19]
        regions[palmar[palmar >= 0]] = REGION_PALMAR
    w[topo.cap, 0] = 1.0
    w[topo.web, 0] = 1.0
    # finger base rings on the palm's top ring: half palm, half the finger(s)
    top_count = np.zeros(topo.n_vertices)
    for finger in FINGERS[1:]:
        top_count[topo.tubes[finger][0]] += 1
    for finger in FINGERS[1:]:
        base = topo.tubes[finger][0]
        mcp = finger_chain(finger)[0]
        w[base, mcp] += 0.5 / top_count[base]
        w[base, 0] = 0.5
    parts = {}
    for finger in FINGERS:
        chain = finger_chain(finger)
        lengths = sk.lengths[list(chain[:3])]
        angles = _FINGER_ANGLES
        for (bone, t, _), ring in zip(stations[finger], topo.tubes[finger][1:]):
            d0 = t * lengths[bone]
            d1 = (1 - t) * lengths[bone]
            wb = np.zeros(N_JOINTS)
            own = 1.0
            if d0 < _BLEND_MM[bone]:
                parent = 0 if bone == 0 else chain[bone - 1]
                own = 0.5 + 0.5 * _smooth(d0 / _BLEND_MM[bone])
                wb[parent] += 1 - own
            if bone < 2 and d1 < _BLEND_MM[bone + 1]:
                nxt = 0.5 - 0.5 * _smooth(d1 / _BLEND_MM[bone + 1])
                wb[chain[bone + 1]] += nxt
                own -= nxt
            wb[chain[bone]] += own
            w[ring] = wb
            dorsal = np.sin(angles) > 0.5
            palmar = np.sin(angles) < -0.3
            regions[ring[palmar]] = REGION_PALMAR
            if bone == 2 and 0.35 <= t <= 0.9 and finger != "thumb":
                regions[ring[dorsal]] = REGION_NAIL
            if finger == "thumb" and bone == 2 and 0.35 <= t <= 0.85:
                regions[ring[dorsal]] = REGION_NAIL
        w[topo.tips[finger], chain[2]] = 1.0
        ids = np.concatenate(topo.tubes[finger][1:] + [np.array([topo.tips[finger]])])
        parts[finger] = (int(ids.min()), int(ids.max()) + 1)
    palm_ids = np.concatenate([r[r >= 0] for r in topo.palm_rings] + [topo.web, topo.cap])
    parts = {"palm": (int(palm_ids.min()), int(palm_ids.max()) + 1), **parts}
    w /= w.sum(axis=1, keepdims=True)
    return w, regions, parts


@functools.lru_cache(maxsize=8)
def template(n_vertices: int = DEFAULT_N_VERTICES) -> Template:
    """The template mesh with ``n_vertices`` vertices (954 by default; cached: do not modify its arrays)."""
    palm_rings, finger_rings, thumb_rings = counts(int(n_vertices))
    topo = build_topology(palm_rings, finger_rings, thumb_rings)
    if topo.n_vertices != n_vertices:
        raise RuntimeError(f"template construction gave {topo.n_vertices} vertices, expected {n_vertices}")
    stations = {f: _stations(thumb_rings if f == "thumb" else finger_rings, f == "thumb") for f in FINGERS}
    weights, regions, parts = _weights_and_regions(topo, stations)
    tpl = Template(n_vertices, topo.faces, weights, regions, parts, (palm_rings, finger_rings, thumb_rings), topo, stations)
    # orient outward: the signed volume of the rest mesh must be positive
    v = tpl.rest_vertices()
    tri = v[tpl.faces]
    vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    if vol < 0:
        object.__setattr__(tpl, "faces", tpl.faces[:, [0, 2, 1]].copy())
    return tpl
