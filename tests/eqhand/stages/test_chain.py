"""The representation chain: links compared on C8 through C8 -> SO(2) -> SO(3), block by block; the
model refuses stages that do not chain (negative controls: wrong count, wrong order of summands)."""

from __future__ import annotations

import pytest
import torch
from model_standins import StandinDecoder, StandinProjection

from eqcheck.groups import SO2, SO3, C
from eqcheck.representations import Representation, irrep, parse_rep, trivial, vector
from eqhand.model import EqHandModel, model_config
from eqhand.stages.chain import RepresentationMismatch, same_on

G45 = C(8).element(index=1)
TINY = dict(encoder_fields=1, latent_fields=1, projection_points=4, projection_hidden=2,
            decoder_hidden_vectors=2, decoder_hidden_tensors=0, decoder_layers=1)


def test_so2_points_are_so3_vectors_on_c8_and_the_order_of_summands_matters():
    assert same_on(3 * (irrep(SO2(), 1) + trivial(SO2())), 3 * vector(SO3()), G45)
    assert not same_on(3 * (trivial(SO2()) + irrep(SO2(), 1)), 3 * vector(SO3()), G45)  # z first: not Rz
    assert not same_on(2 * vector(SO3()), 3 * vector(SO3()), G45)
    assert not same_on(irrep(SO2(), 1), irrep(SO2(), 2), G45)
    assert same_on(irrep(SO2(), 1), irrep(SO2(), 3), C(8).element(index=4))  # both -I at 180 degrees


def test_the_model_chains_and_its_declarations_parse_back():
    torch.manual_seed(0)
    model = EqHandModel(model_config("small", **TINY))
    # every declaration on points has a parsable text; the camera frame's output, the conjugate
    # P V P with P = diag(1, -1, -1), is a change of basis the text form has no name for
    reps = [model.vector_map.out_rep, model.projection.in_rep, model.projection.out_rep, model.decoder.in_rep,
            model.decoder.out_rep, model.camera_frame.in_rep]
    for rep in reps:
        assert same_on(parse_rep(str(rep)), rep, G45), str(rep)
    assert model.out_rep is model.camera_frame.out_rep and model.symmetry.name == "ImageToMesh(C8)"


def test_stages_that_do_not_chain_are_refused_at_build_time():
    cfg = model_config("small", **TINY)
    vectors = cfg.vector_count
    EqHandModel(cfg, projection=StandinProjection(vectors, 4), decoder=StandinDecoder(4))  # chains
    with pytest.raises(RepresentationMismatch, match="stage 'projection' produces .* but stage 'decoder' expects"):
        EqHandModel(cfg, projection=StandinProjection(vectors, 5), decoder=StandinDecoder(4))
    swapped = StandinProjection(vectors, 4)
    swapped.out_rep = 4 * (trivial(SO2()) + irrep(SO2(), 1))  # same dimension, wrong law
    with pytest.raises(RepresentationMismatch, match="'projection'"):
        EqHandModel(cfg, projection=swapped, decoder=StandinDecoder(4))
    undeclared = StandinDecoder(4)
    del undeclared.in_rep
    with pytest.raises(RepresentationMismatch, match="decoder.in_rep is missing"):
        EqHandModel(cfg, projection=StandinProjection(vectors, 4), decoder=undeclared)
