"""Camera frame: math-frame model units -> camera-frame millimetres, ``F(v) = s v P``.

``F(v R^T) == F(v) (P R P)^T`` for every rotation R in SO(3) (the frame's declared ``in_rep`` ->
``out_rep``). Rotations about z alone would not test it: ``P`` commutes with them up to the sign
of the angle, so a defect that commutes with z-rotations (a reflection of z, a fixed turn about
z) would pass; Haar-random rotations do not.
"""

from __future__ import annotations

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

import eqcheck
from eqcheck import SO3, RepAction
from eqcheck.strategies import generic_elements, with_special_examples

pytestmark = pytest.mark.equivariance

G = SO3()


@pytest.fixture(scope="module")
def frame(emlp_model):
    return emlp_model.camera_frame


def actions(frame):
    n = frame.num_points
    return RepAction(frame.in_rep, shape=(n, 3)), RepAction(frame.out_rep, shape=(n, 3))



@with_special_examples(G, seed=0)
@given(g=generic_elements(G), seed=st.integers(0, 2**16))
def test_frame_commutes_with_so3(frame, g, seed):
    x = torch.randn(2, frame.num_points, 3, generator=torch.Generator().manual_seed(seed))
    eqcheck.assert_equivariant(frame, x, *actions(frame), elements=[g], model="EMLP", stage="camera frame",
                               name="camera frame: 954 V (math) -> 954 V (camera), SO(3)")


@pytest.mark.parametrize("defect", ["tanh", "reflect z", "turn about z"])
def test_negative_controls_fail(frame, defect):
    """Defects that keep the end-to-end C8 law about the optical axis (or most of it) but break the
    frame's declared SO(3) law: the check must fail at Haar-random rotations."""
    rz = torch.tensor([[0.866, -0.5, 0.0], [0.5, 0.866, 0.0], [0.0, 0.0, 1.0]])
    broken = {
        "tanh": lambda v: torch.tanh(frame(v) / 100.0) * 100.0,
        "reflect z": lambda v: frame(v) * torch.tensor([1.0, 1.0, -1.0]),
        "turn about z": lambda v: frame(v) @ rz.T,
    }[defect]
    x = torch.randn(2, frame.num_points, 3, generator=torch.Generator().manual_seed(1))
    gs = G.sample(4, generator=3)
    ok = eqcheck.check_equivariance(frame, x, *actions(frame), elements=gs, record=False)
    bad = eqcheck.check_equivariance(broken, x, *actions(frame), elements=gs, record=False)
    assert ok.status == "passed", eqcheck.format_result(ok)
    assert bad.status == "failed", eqcheck.format_result(bad)
    print(f"frame {defect}: worst {max(e.rel_max for e in bad.elements):.3g} vs correct "
          f"{max(e.rel_max for e in ok.elements):.3g}")
