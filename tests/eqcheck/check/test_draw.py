"""Inputs drawn from the input action: shapes, seeds, dtypes, and a refusal naming the fix."""

import pytest
import torch

from eqcheck.actions import ImageRotation, Pair, RepAction, Structured
from eqcheck.check.draw import GRID_SIZE, draw_input
from eqcheck.errors import InvalidArgument
from eqcheck.groups import C


def test_shapes_seeds_and_dtypes():
    act = RepAction("O(3): 4x0e + 2x1o")
    a = draw_input(act, seed=3, dtype=torch.float32)
    b = draw_input(act, seed=3, dtype=torch.float64)
    assert a.shape == (4, 10) and a.dtype == torch.float32 and b.dtype == torch.float64
    assert torch.allclose(a.double(), b, atol=1e-6)  # the same draw, cast
    assert not torch.equal(a, draw_input(act, seed=4, dtype=torch.float32))
    pair = draw_input(Pair(act, RepAction("O(3): 1o")), seed=0, dtype=torch.float32, batch=2)
    assert [tuple(t.shape) for t in pair] == [(2, 10), (2, 3)]
    d = draw_input(Structured(h=act), seed=0, dtype=torch.float32)
    assert list(d) == ["h"] and d["h"].shape == (4, 10)
    assert draw_input(RepAction("SO(3): vector", shape=(1, 3)), seed=0, dtype=torch.float32).shape == (4, 1, 3)


def test_escnn_fields_on_an_odd_grid():
    escnn = pytest.importorskip("escnn")
    from escnn import gspaces, nn

    from eqcheck.actions import FieldTypeAction

    gs = gspaces.rot2dOnR2(4)
    x = draw_input(FieldTypeAction(nn.FieldType(gs, 3 * [gs.regular_repr])), seed=0, dtype=torch.float32)
    assert x.shape == (2, 12, GRID_SIZE[2], GRID_SIZE[2]) and GRID_SIZE[2] % 2 == 1


def test_what_cannot_be_drawn_is_refused_with_the_fix():
    with pytest.raises(InvalidArgument, match="cannot be drawn from ImageRotation.*inputs="):
        draw_input(ImageRotation(C(4)), seed=0, dtype=torch.float32)
    with pytest.raises(InvalidArgument, match="floating"):
        draw_input(RepAction("SO(3): vector"), seed=0, dtype=torch.int64)
