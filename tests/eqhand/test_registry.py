"""build_model: every name and size builds a model with the common interface, overrides are
validated, sizes and schedules are separate names, the GNN takes the template's topology (or
faces=...), and devices are chosen."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from eqhand.baselines import GNNBaseline, MLPBaseline
from eqhand.model import EqHandModel
from eqhand.errors import UsageError
from eqhand.registry import MODEL_NAMES, SCHEDULE_NAMES, SIZE_NAMES, build_model, default_device, template_faces

TINY = {
    "emlp": dict(encoder_fields=1, latent_fields=1, projection_points=2, projection_hidden=2,
                 decoder_hidden_vectors=2, decoder_hidden_tensors=0, decoder_layers=1),
    "mlp": dict(image_size=32, channels=2, encoder_widths=(), latent=8, reshaper_hidden=(), decoder_hidden=()),
    "gnn": dict(image_size=32, channels=2, encoder_widths=(), latent=8, reshaper_hidden=(), gnn_hidden=(2,)),
}


@pytest.mark.parametrize("name, cls", [("emlp", EqHandModel), ("mlp", MLPBaseline), ("gnn", GNNBaseline)])
def test_every_model_has_the_common_interface(name, cls):
    torch.manual_seed(0)
    model = build_model(name, "small", **TINY[name])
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
    a = build_model("gnn", "small", **TINY["gnn"])
    b = build_model("gnn", "small", faces=chain, **TINY["gnn"])
    assert not torch.equal(a.decoder.laplacian.to_dense(), b.decoder.laplacian.to_dense())


def test_names_sizes_and_overrides_are_validated():
    assert MODEL_NAMES == ("emlp", "mlp", "gnn") and SIZE_NAMES == ("paper", "small")
    assert SCHEDULE_NAMES == ("paper", "cpu", "real-pretrain", "real")
    with pytest.raises(UsageError, match="unknown model 'cnn'"):
        build_model("cnn")
    with pytest.raises(UsageError, match=r"unknown model size \(of 'mlp'\) 'large'; choose one of \['paper', 'small'\]"):
        build_model("mlp", "large")
    # a schedule's name is not a size (it was an alias once): the error says which size it trains
    with pytest.raises(UsageError, match="'cpu' is a training schedule; it trains the 'small' size"):
        build_model("mlp", "cpu")
    with pytest.raises(UsageError, match="unknown baseline settings \\['fields'\\]"):
        build_model("mlp", "small", fields=2)
    with pytest.raises(UsageError, match="unknown EqHandModel settings \\['latent'\\]"):
        build_model("emlp", "small", latent=2)
    with pytest.raises(UsageError, match="faces"):
        build_model("mlp", "small", faces=np.zeros((1, 3), dtype=np.int64))


def test_device_selection():
    assert default_device().type == ("cuda" if torch.cuda.is_available() else "cpu")
    model = build_model("mlp", "small", device="auto", **TINY["mlp"])
    assert next(model.parameters()).device.type == default_device().type
    assert next(build_model("mlp", "small", device="cpu", **TINY["mlp"]).parameters()).device.type == "cpu"


def test_the_cli_and_the_parameter_table_offer_the_registry_names():
    from eqhand.apps.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command").choices
    train = {a.dest: a for a in sub["train"]._actions}
    assert tuple(train["model"].choices) == MODEL_NAMES and tuple(train["preset"].choices) == SCHEDULE_NAMES
    assert tuple(train["model_preset"].choices) == SIZE_NAMES
    compare = {a.dest: a for a in sub["compare"]._actions}
    assert tuple(compare["models"].choices) == MODEL_NAMES and tuple(compare["preset"].choices) == SCHEDULE_NAMES
    assert not set(SIZE_NAMES) & {"cpu"}  # a schedule's name is not also a size


@pytest.mark.parametrize("pooling", ["max", "average", "antialiased"])
def test_encoder_pooling_is_a_model_config_field(pooling):
    """``encoder_pooling`` reaches the encoder (train's ``model_overrides`` and checkpoints carry it);
    the default is the paper's max pool, and a wrong name is refused with the choices."""
    tiny = dict(image_size=32, encoder_fields=1, latent_fields=1, num_blocks=1, projection_points=4,
                projection_hidden=4, decoder_hidden_vectors=4, decoder_hidden_tensors=1)
    model = build_model("emlp", "small", encoder_pooling=pooling, **tiny)
    assert model.encoder.pooling == pooling == model.config.encoder_pooling
    assert build_model("emlp", "small", **tiny).encoder.pooling == "max"
    with pytest.raises(ValueError, match="must be one of"):
        build_model("emlp", "small", encoder_pooling="median", **tiny)
