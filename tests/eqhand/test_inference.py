"""eqhand.inference: a checkpoint -> a predictor whose output is the model's on the resized batch,
with the faces, image size and camera the checkpoint records; a checkpoint of another mesh is refused."""

import pytest
import torch

from eqhand.checkpoint import CheckpointMismatch
from eqhand.data.resize import resize_images
from eqhand.inference import load_predictor, model_from_checkpoint
from eqhand.presets import TrainConfig
from eqhand.train import train
from training_standins import TOPOLOGY_HASH, BarData, faces, model_fn, neighbours


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    cfg = TrainConfig(model="standin_plain", model_overrides={"width": 4}, epochs=1, batch_size=4, lr=1e-2,
                      image_size=16, val_split=None, max_steps=1, preset="test")
    train(cfg, out_dir=out, train_set=BarData(4), model_fn=model_fn, neighbours=neighbours(),
          topology_hash=TOPOLOGY_HASH, progress=False)
    return out / "latest.pt"


def test_predictor_is_the_model_on_the_resized_batch(checkpoint):
    p = load_predictor(checkpoint, device="cpu", model_fn=model_fn, topology_hash=TOPOLOGY_HASH, faces=faces())
    assert p.image_size == 16 and not p.model.training and p.faces.shape == faces().shape
    assert p.camera is not None and set(p.camera) >= {"fx_over_width", "centroid_depth_mm"}
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        expected = p.model(resize_images(x, 16))
    assert torch.equal(p(x), expected) and p(x).shape == (2, 954, 3)
    # negative control: without the resize the model sees another input and answers differently
    with torch.no_grad():
        assert not torch.equal(p.model(torch.nn.functional.interpolate(x, size=16)), expected)


def test_another_mesh_topology_is_refused(checkpoint):
    with pytest.raises(CheckpointMismatch):
        model_from_checkpoint(checkpoint, model_fn=model_fn, topology_hash="another-mesh")
