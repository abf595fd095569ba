"""eqhand.inference: a checkpoint -> a predictor whose output is the model's on the resized batch,
with the mesh, image size, camera and joint regressor resolved once; a checkpoint of another mesh
is refused. The handedness scheme, property-tested:

    f_hand(flip(x), not h) == M f_hand(x, h)        (exact, bit for bit)

for a right-hand model wrapped by ``predict_hand``; negative control: the bare model (a CNN is
not mirror-equivariant) breaks it.
"""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from eqhand.checkpoint import CheckpointMismatch
from eqhand.data.resize import resize_images
from eqhand.errors import UsageError
from eqhand.hand.handedness import mirror_image, mirror_points
from eqhand.hand.joints import JointRegressor
from eqhand.inference import FixedHand, load_predictor, model_from_checkpoint, predict_hand
from eqhand.blueprint import Blueprint
from eqhand.hand.mesh import Mesh
from training_standins import blueprint, faces, model_fn, neighbours, one_step_checkpoint


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return one_step_checkpoint(tmp_path_factory.mktemp("run"))


def test_predictor_is_the_model_on_the_resized_batch(checkpoint):
    p = load_predictor(checkpoint, device="cpu", blueprint=blueprint())
    assert p.image_size == 16 and not p.model.training and p.mesh.faces.shape == faces().shape
    assert p.camera is not None and set(p.camera) >= {"fx_over_width", "centroid_depth_mm"}
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        expected = p.model(resize_images(x, 16))
    # exact by construction: the same operations on the same values in one process
    assert torch.equal(p(x), expected) and p(x).shape == (2, 954, 3)
    # negative control: without the resize the model sees another input and answers differently
    with torch.no_grad():
        assert not torch.equal(p.model(torch.nn.functional.interpolate(x, size=16)), expected)


def test_another_mesh_topology_is_refused(checkpoint):
    with pytest.raises(CheckpointMismatch):
        model_from_checkpoint(checkpoint, blueprint=Blueprint(model_fn, Mesh(faces(), "another-mesh", neighbours())))

def test_the_predictor_holds_the_mesh_and_no_regressor_for_a_foreign_topology(checkpoint):
    p = load_predictor(checkpoint, device="cpu", blueprint=blueprint())
    assert p.mesh.topology_hash == "standin-chain-954" and p.mesh.n_vertices == 954
    assert p.regressor is None and "topology" in p.regressor_note  # the template's regressor does not fit the chain
    assert p.predict(torch.rand(1, 3, 16, 16)).joints is None


def test_handedness_is_a_seam_per_image(checkpoint):
    """A Handedness callable decides per image; its flags go through predict_hand (flip + mirror)."""
    x = torch.rand(2, 3, 16, 16, generator=torch.Generator().manual_seed(3))
    flags = torch.tensor([True, False])
    p = load_predictor(checkpoint, device="cpu", blueprint=blueprint(), hand=lambda images: flags)
    answer = p.predict(x)
    with torch.no_grad():
        expected = predict_hand(p.model, x, flags)
    assert torch.equal(answer.vertices, expected) and answer.hands == ["left", "right"]
    left = load_predictor(checkpoint, device="cpu", blueprint=blueprint(), hand="left")
    assert torch.equal(left(x)[0], expected[0]) and not torch.equal(left(x)[1], expected[1])  # control
    assert torch.equal(load_predictor(checkpoint, device="cpu", blueprint=blueprint())(x)[1], expected[1])


def test_joints_are_the_regressor_of_each_mesh_whatever_the_batch(checkpoint):
    p = load_predictor(checkpoint, device="cpu", blueprint=blueprint())
    w = np.random.default_rng(0).random((21, 954))
    p.regressor = JointRegressor(w / w.sum(1, keepdims=True), "standin-chain-954")
    x = torch.rand(3, 3, 16, 16, generator=torch.Generator().manual_seed(4))
    answer = p.predict(x)
    assert answer.joints.shape == (3, 21, 3) and answer.joints.dtype == torch.float64
    for i in range(3):
        assert torch.equal(answer.joints[i], p.regressor(answer.vertices[i].double()))
        assert torch.equal(p.predict(x[i:i + 1]).joints[0], p.regressor(p(x[i:i + 1])[0].double()))


def test_an_unknown_hand_is_a_usage_error():
    with pytest.raises(UsageError, match="one of"):
        FixedHand("middle")


class TinyCNN(torch.nn.Module):
    """Not mirror-equivariant: conv + flatten + linear to (B, 954, 3)."""

    def __init__(self, size=16):
        super().__init__()
        torch.manual_seed(0)
        self.conv = torch.nn.Conv2d(3, 4, 3, padding=1)
        self.lin = torch.nn.Linear(4 * size * size, 954 * 3)

    def forward(self, x):
        return self.lin(torch.relu(self.conv(x)).flatten(1)).reshape(-1, 954, 3) * 50.0


MODEL = TinyCNN()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), flags=st.lists(st.booleans(), min_size=1, max_size=4))
def test_mirrored_image_gives_mirrored_mesh_exactly(seed, flags):
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(len(flags), 3, 16, 16, generator=g)
    h = torch.tensor(flags)
    with torch.no_grad():
        a = predict_hand(MODEL, mirror_image(x), ~h)
        b = mirror_points(predict_hand(MODEL, x, h))
    # exact by construction: mirroring twice gives the same pixels, so the model runs the same operations
    assert torch.equal(a, b)


def test_negative_control_bare_model_breaks_the_identity():
    x = torch.rand(2, 3, 16, 16, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        err = (MODEL(mirror_image(x)) - mirror_points(MODEL(x))).abs().max()
        # and a wrapper that flips the image but forgets to mirror the output
        forgot = MODEL(torch.flip(mirror_image(x), dims=(-1,)))
        good = predict_hand(MODEL, mirror_image(x), True)
    assert err > 1.0
    assert (forgot - good).abs().max() > 1.0


def test_predict_hand_checks_the_flags():
    with pytest.raises(ValueError, match="handedness flags"):
        predict_hand(MODEL, torch.rand(3, 3, 16, 16), [True, False])
