"""The Action interface shared by every action: exports, exact_elements, purity, devices."""

import types

import pytest
import torch

import eqcheck.actions as actions
import eqcheck.errors as errors
import eqcheck.groups as groups
import eqcheck.representations as representations
from eqcheck.actions import Action, ImageRotation, ImageToMesh, Pair, PointsRotation, RepAction, Trivial
from eqcheck.errors import EqcheckError
from eqcheck.groups import SO2, SO3, C
from eqcheck.representations import irrep, vector


@pytest.mark.parametrize("mod", [actions, errors, groups, representations], ids=lambda m: m.__name__)
def test_all_lists_exactly_the_public_names(mod):
    """Every public name defined in the module (or its package) is exported, and nothing else."""
    public = {
        n for n, v in vars(mod).items()
        if not n.startswith("_") and not isinstance(v, types.ModuleType)
        and getattr(v, "__module__", "").startswith(mod.__name__)
    }
    assert set(mod.__all__) == public
    assert all(hasattr(mod, n) for n in mod.__all__)


def test_action_is_abstract_and_subclassable():
    with pytest.raises(TypeError):
        Action(C(4))

    class Negate(Action):
        name = "negate"

        def validate(self, x):
            pass

        def apply(self, g, x):
            return -x if g.index % 2 else x

    act = Negate(C(4))
    assert act(C(4).element(index=1), 2) == -2 and act.is_exact(C(4).identity())
    assert act(C(2).element(index=1), 2) == 2  # C2 element 1 embeds as C4 element 2


def test_exact_elements_semantics():
    assert [g.index for g in ImageRotation(C(8)).exact_elements()] == [0, 2, 4, 6]
    assert [g.index for g in PointsRotation(C(8)).exact_elements()] == list(range(8))
    assert [g.degrees for g in ImageToMesh(SO2()).exact_elements()] == [0, 90, 180, 270]
    with pytest.raises(EqcheckError, match="every element of SO\\(3\\) acts exactly"):
        PointsRotation(SO3()).exact_elements()


DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_every_action_keeps_dtype_and_device_and_does_not_modify_its_input(device, dtype):
    G = C(8)
    cases = [
        (ImageRotation(G, mask="circle"), torch.rand(2, 3, 9, 9)),
        (ImageRotation(G, interpolation="bicubic"), torch.rand(2, 3, 8, 8)),
        (RepAction(3 * irrep(G, 1)), torch.randn(4, 6)),
        (RepAction(vector(SO3()), group=G), torch.randn(4, 3)),
        (PointsRotation(G, frame="camera"), torch.randn(2, 5, 3)),
        (Trivial(G), torch.randn(3)),
    ]
    for act, x in cases:
        x = x.to(device=device, dtype=dtype)
        x0 = x.clone()
        for g in (G.element(index=1), G.element(index=2)):
            y = act(g, x)
            assert y.dtype == dtype and y.device == x.device and y.shape == x.shape, act.name
            # exact by construction: the input must be left untouched (nothing computed)
            assert torch.equal(x, x0), act.name
            if device != "cpu":
                assert torch.allclose(y.cpu(), act(g, x.cpu()), atol=1e-5), act.name
    pair = Pair(*[a for a, _ in cases[:2]])
    out = pair(G.element(index=1), (cases[0][1].to(device, dtype), cases[1][1].to(device, dtype)))
    assert all(o.device.type == device for o in out)
