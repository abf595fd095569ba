"""E(n) and SE(n): the semidirect law, the homogeneous matrix, the sampling box, embeddings."""

import doctest

import pytest
import torch

import eqcheck.groups.euclidean
from eqcheck.errors import InvalidArgument
from eqcheck.groups import O3, SO3, E, parse_group

from .axioms import check_axioms


def test_doctest():
    r = doctest.testmod(eqcheck.groups.euclidean)
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("G", [E(2), E(3), E(3, reflections=False), E(2, box=5.0, reflections=False)], ids=str)
def test_axioms(G):
    check_axioms(G, orthogonal=False)


def test_acts_on_points_as_rigid_motion():
    G = E(3)
    g, h = G.sample(2, generator=4)
    p = torch.randn(3, dtype=torch.float64)

    def act(k, x):
        return (k.matrix @ torch.cat((x, torch.ones(1, dtype=torch.float64))))[:3]

    assert torch.allclose(act(g * h, p), act(g, act(h, p)), atol=1e-12)
    R, t = G.rotation_part(g).matrix, g.translation
    assert torch.allclose(act(g, p), R @ p + t, atol=1e-12)


def test_box_bounds_translations():
    G = E(3, box=0.5)
    ts = torch.stack([g.translation for g in G.sample(500, generator=0)])
    assert ts.abs().max() <= 0.5 and ts.abs().max() > 0.45
    assert G.name == "E(3, box=0.5)" and parse_group(G.name) == G
    with pytest.raises(InvalidArgument, match="positive"):
        E(3, box=-1.0)
    with pytest.raises(InvalidArgument, match="3 numbers"):
        E(3).element(translation=(1.0, 2.0))


def test_embeddings_and_parity():
    r = SO3().element(degrees=90)
    assert E(3).coerce(r).translation.abs().max() == 0  # exact by construction: no translation is set
    assert E(3).coerce(O3().inversion()).parity == -1
    assert E(3).coerce(E(3, reflections=False).sample(1, generator=0)[0]).parity == 1
    with pytest.raises(InvalidArgument):
        E(3, reflections=False).coerce(O3().inversion())
