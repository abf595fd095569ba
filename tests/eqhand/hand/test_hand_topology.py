"""The template's topology: closed genus-0 surface (V - E + F = 2), every edge in two faces."""

import doctest
import importlib

import numpy as np
import pytest

from eqhand.hand.topology import build_topology, counts


def test_doctest():
    r = doctest.testmod(importlib.import_module("eqhand.hand.topology"))
    assert r.attempted > 0 and r.failed == 0


@pytest.mark.parametrize("n", [954, 1034])
def test_closed_genus_zero(n):
    t = build_topology(*counts(n))
    edges = np.sort(np.concatenate([t.faces[:, [0, 1]], t.faces[:, [1, 2]], t.faces[:, [2, 0]]]), axis=1)
    uniq, mult = np.unique(edges, axis=0, return_counts=True)
    assert t.n_vertices == n and (mult == 2).all()
    assert t.n_vertices - len(uniq) + len(t.faces) == 2


def test_refuses_an_impossible_count():
    with pytest.raises(ValueError, match="2 mod 4"):
        counts(955)
