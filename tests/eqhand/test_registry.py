"""build_model: every name and preset builds a model with the common interface, overrides are
validated, the GNN takes the template's topology (or faces=...), and devices are chosen."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from eqhand.baselines import GNNBaseline, MLPBaseline
from eqhand.model import EqHandModel
from eqhand.registry import MODEL_NAMES, PRESET_NAMES, build_model, default_device, template_faces

TINY = {
    "emlp": dict(encoder_fields=1, latent_fields=1, projection_points=2, projection_hidden=2,
                 decoder_hidden_vectors=2, decoder_hidden_tensors=0, decoder_layers=1),
    "mlp": dict(image_size=32, channels=2, encoder_widths=(), latent=8, reshaper_hidden=(), decoder_hidden=()),
    "gnn": dict(image_size=32, channels=2, encoder_widths=(), latent=8, reshaper_hidden=(), gnn_hidden=(2,)),
}


@pytest.mark.parametrize("name, cls", [("emlp", EqHandModel), ("mlp", MLPBaseline), ("gnn", GNNBaseline)])
def test_every_model_has_the_common_interface(name, cls):
    torch.manual_seed(0)
    model = build_model(name, "cpu", **TINY[name])
    assert isinstance(model, cls)
    with torch.no_grad():
        y = model.eval()(torch.rand(2, 3, 32, 32))
    assert y.shape == (2, 954, 3) and y.dtype == torch.float32 and torch.isfinite(y).all()
    for part in ("encoder", "reshaper", "decoder") if name != "emlp" else ("encoder", "vector_map", "projection", "decoder"):
        assert isinstance(getattr(model, part), torch.nn.Module)


def test_gnn_uses_the_template_topology_or_given_faces():
    faces = template_faces()
    assert faces.dtype == torch.int64 and faces.shape[1] == 3 and int(faces.max()) == 953
    chain = np.array([[i, i + 1, i + 2] for i in range(0, 952)], dtype=np.int64)
    a = build_model("gnn", "cpu", **TINY["gnn"])
    b = build_model("gnn", "cpu", faces=chain, **TINY["gnn"])
    assert not torch.equal(a.decoder.laplacian.to_dense(), b.decoder.laplacian.to_dense())


def test_names_presets_and_overrides_are_validated():
    assert MODEL_NAMES == ("emlp", "mlp", "gnn") and PRESET_NAMES == ("paper", "small", "cpu")
    with pytest.raises(ValueError, match="unknown model 'cnn'"):
        build_model("cnn")
    with pytest.raises(ValueError, match="unknown preset 'large'"):
        build_model("mlp", "large")
    with pytest.raises(ValueError, match="unknown baseline settings \\['fields'\\]"):
        build_model("mlp", "small", fields=2)
    with pytest.raises(ValueError, match="unknown EqHandModel settings \\['latent'\\]"):
        build_model("emlp", "small", latent=2)
    with pytest.raises(ValueError, match="faces"):
        build_model("mlp", "small", faces=np.zeros((1, 3), dtype=np.int64))


def test_device_selection():
    assert default_device().type == ("cuda" if torch.cuda.is_available() else "cpu")
    model = build_model("mlp", "cpu", device="auto", **TINY["mlp"])
    assert next(model.parameters()).device.type == default_device().type
    assert next(build_model("mlp", "cpu", device="cpu", **TINY["mlp"]).parameters()).device.type == "cpu"
