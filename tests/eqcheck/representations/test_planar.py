"""D_N / O(2) irreps: homomorphisms (tested with all reps in test_representations) whose
characters equal escnn's irreps of the same frequency and reflection sign."""

import doctest

import numpy as np
import pytest

import eqcheck.representations.planar
import eqcheck.representations.symmetric
from eqcheck.errors import InvalidArgument
from eqcheck.groups import SO3, D, S
from eqcheck.representations.symmetric import sign
from eqcheck.representations import irrep


@pytest.mark.parametrize("mod", [eqcheck.representations.planar, eqcheck.representations.symmetric])
def test_doctests(mod):
    r = doctest.testmod(mod)
    assert r.attempted > 0 and r.failed == 0


def test_characters_match_escnn_dihedral():
    from escnn import group

    G = group.dihedral_group(4)
    ours = {(0, 0): irrep(D(4), 0), (1, 0): irrep(D(4), 0, -1), (1, 1): irrep(D(4), 1),
            (1, 2): irrep(D(4), 2, -1), (0, 2): irrep(D(4), 2, 1)}
    for (j, k), rep in ours.items():
        theirs = G.irrep(j, k)
        for g in D(4).elements():
            e = G.element((g.key[1], g.key[0]))
            assert abs(np.trace(theirs(e)) - rep.character(g)) < 1e-9, (j, k, g.label)


def test_errors():
    with pytest.raises(InvalidArgument, match="0..2"):
        irrep(D(4), 3)
    with pytest.raises(InvalidArgument, match="no parity variant"):
        irrep(D(8), 1, -1)
    with pytest.raises(InvalidArgument, match="sign\\(group\\) needs S\\(n\\)"):
        sign(SO3())
    assert sign(S(4))(S(4).element(cycles=[(0, 1, 2)])).item() == 1.0  # exact by construction: an integer sign
