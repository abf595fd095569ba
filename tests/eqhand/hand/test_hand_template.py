import numpy as np
import pytest

from eqhand.hand import HandPose, articulate
from eqhand.hand.kinematics import DOF_NAMES, N_DOF, rest_skeleton
from eqhand.hand.template import template, topology_hash


@pytest.fixture(scope="module")
def tpl():
    return template()


def test_exactly_954_vertices_closed_consistent_outward(tpl):
    assert tpl.n_vertices == 954
    f = tpl.faces
    assert f.shape == (1904, 3) and f.dtype == np.int64
    assert set(np.unique(f)) == set(range(954))  # every vertex used
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    # consistent winding: every directed edge once, and its reverse once (closed 2-manifold)
    keys = directed[:, 0] * 954 + directed[:, 1]
    assert len(np.unique(keys)) == len(keys)
    rev = set((directed[:, 1] * 954 + directed[:, 0]).tolist())
    assert rev == set(keys.tolist())
    edges = tpl.edges()
    assert tpl.n_vertices - len(edges) + len(f) == 2  # Euler characteristic of a sphere
    v = tpl.rest_vertices()
    tri = v[f]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    assert volume > 0  # outward normals
    assert 2.0e5 < volume < 6.0e5  # mm^3: about 250 cm^3 here; real adult hands are 250-450 cm^3


def test_winding_negative_control(tpl):
    f = tpl.faces.copy()
    f[0] = f[0][[0, 2, 1]]
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    keys = directed[:, 0] * 954 + directed[:, 1]
    assert len(np.unique(keys)) < len(keys)


def test_mesh_dimensions_mm(tpl):
    v = tpl.rest_vertices()
    extent = v.max(axis=0) - v.min(axis=0)
    assert 175 < -v[:, 1].min() < 186  # wrist to the middle fingertip
    assert 80 < extent[0] < 140  # across, with the thumb
    lo, hi = tpl.parts["palm"]
    palm = v[lo:hi]
    assert 25 < np.ptp(palm[:, 2]) < 45  # palm thickness (wrist ~36 mm)
    assert 70 < np.ptp(palm[:, 0]) < 95  # palm width


def test_graph_helpers(tpl):
    nb = tpl.neighbours()
    assert len(nb) == 954 and min(map(len, nb)) >= 3
    for i in (0, 100, 500, 953):
        for j in nb[i]:
            assert i in nb[j]
    table, deg = tpl.neighbour_index()
    assert table.shape == (954, deg.max()) and (table[0, deg[0]:] == -1).all()
    a = tpl.adjacency(dense=True)
    assert (a == a.T).all() and a.sum() == 2 * len(tpl.edges()) and np.all(np.diag(a) == 0)
    lap = tpl.laplacian(normalized=False, dense=True)
    assert np.allclose(lap.sum(axis=1), 0)
    nl = tpl.laplacian(dense=True)
    ev = np.linalg.eigvalsh(nl)
    assert ev.min() > -1e-9 and ev.max() <= 2 + 1e-9
    assert np.isclose(ev[1], ev[1]) and ev[1] > 1e-6  # one connected component: a single zero eigenvalue
    s = tpl.scaled_laplacian(dense=True)
    es = np.linalg.eigvalsh(s)
    assert es.min() >= -1 - 1e-9 and np.isclose(es.max(), 1.0)


def test_topology_hash_is_stable_and_sensitive(tpl):
    h = tpl.topology_hash()
    assert h == template().topology_hash() == topology_hash(tpl.faces, 954)
    assert len(h) == 64
    f = tpl.faces.copy()
    f[[0, 1]] = f[[1, 0]]
    assert topology_hash(f, 954) != h  # negative control


def test_other_vertex_counts():
    t = template(958)
    assert t.n_vertices == 958 and t.faces.shape == (2 * 958 - 4, 3)
    with pytest.raises(ValueError, match="2 mod 4"):
        template(955)


def test_bending_a_joint_bends_the_surface(tpl):
    rest, _ = articulate(HandPose.zero())
    a = np.zeros(N_DOF)
    a[DOF_NAMES.index("index_pip_flex")] = np.radians(80)
    bent, _ = articulate(HandPose(a))
    moved = np.linalg.norm(bent - rest, axis=1)
    lo, hi = tpl.parts["index"]
    palm = tpl.parts["palm"]
    assert moved[palm[0]:palm[1]].max() == 0  # the palm stays (exact by construction: its transform is the identity)
    assert moved[tpl.parts["middle"][0]:tpl.parts["middle"][1]].max() == 0
    assert moved[lo:hi].max() > 30  # the index tip swings by several cm
    # the surface stays connected: no edge is stretched to more than twice its rest length
    e = tpl.edges()
    r = np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1)
    b = np.linalg.norm(bent[e[:, 0]] - bent[e[:, 1]], axis=1)
    assert (b / r).max() < 2.0
    assert rest_skeleton().joints.shape == (21, 3)
