"""escnn representations of any group read directly, with escnn's matrices and element map."""

import numpy as np
import pytest
import torch

escnn = pytest.importorskip("escnn")
from escnn import gspaces  # noqa: E402

from eqcheck.errors import InvalidArgument  # noqa: E402
from eqcheck.groups import O2, O3, SO3, D, Octahedral  # noqa: E402
from eqcheck.interop.escnn import eqcheck_group, escnn_element, from_escnn  # noqa: E402
from eqcheck.representations import irrep  # noqa: E402


def _hom(rep, els):
    return max((rep(a) @ rep(b) - rep(a * b)).abs().max().item() for a in els for b in els)


@pytest.mark.parametrize("make, group", [
    (lambda: gspaces.flipRot2dOnR2(4), D(4)),
    (lambda: gspaces.flipRot2dOnR2(-1, maximum_frequency=3), O2()),
    (lambda: gspaces.octaOnR3(), Octahedral()),
    (lambda: gspaces.fullOctaOnR3(), Octahedral(reflections=True)),
    (lambda: gspaces.rot3dOnR3(maximum_frequency=2), SO3()),
    (lambda: gspaces.flipRot3dOnR3(maximum_frequency=2), O3()),
], ids=["D4", "O2", "octa", "fullocta", "SO3", "O3"])
def test_groups_and_element_maps(make, group):
    gs = make()
    assert eqcheck_group(gs) == group
    els = group.elements()[:12] if group.is_finite else group.special_elements()[:6] + group.sample(4, generator=0)
    for g in els:
        assert np.allclose(np.asarray(gs.basespace_action(escnn_element(gs, g))), g.matrix.numpy(), atol=1e-9)
    rep = from_escnn(gs.regular_repr if group.is_finite else gs.irrep(*((1, 1) if group == O2() else (1,) if group == SO3() else (1, 1))), gs)
    assert _hom(rep, els[:6]) < 1e-9


def test_dihedral_and_o3_irreps_read_directly():
    gs = gspaces.flipRot2dOnR2(4)
    rep = from_escnn(gs.irrep(1, 1))
    g = D(4).element(index=1, flip=True)
    assert torch.allclose(rep(g), torch.as_tensor(gs.irrep(1, 1)(escnn_element(gs, g)), dtype=torch.float64))
    # escnn's O(3) irrep (1, odd) is equivalent to eqcheck's 1o: equal characters
    o3 = gspaces.flipRot3dOnR3(maximum_frequency=1)
    theirs = from_escnn(o3.fibergroup.irrep(1, 1), o3)
    for h in O3().sample(5, generator=1):
        assert abs(theirs.character(h) - irrep(O3(), 1, -1).character(h)) < 1e-9
    with pytest.raises(InvalidArgument, match="expects an escnn Representation"):
        from_escnn("regular")
