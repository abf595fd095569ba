"""The project's property suites against mutants of the project's model: the fast subset of
``make mutants`` (which runs every applicable mutant, float32 and float64, in under 10 minutes).

Each case runs one pytest subprocess, ``pytest -x --eqcheck-mutant=ID properties/test_<stage>.py -k
"not negative_control"``, and requires a kill by a test of the model itself. The three are those the C4-only suites used to miss: fibre channels swapped in
pairs at the encoder (exact at the quarter turns, wrong at 45 degrees), the wrong frequency 5 at the
vector map (also C4-exact), and a fixed rotation about z after the decoder (exact for every
rotation about z, wrong for SO(3)).
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from eqcheck.mutants import mutants_for
from eqcheck.mutants.runner import run_one

ROOT = Path(__file__).resolve().parents[3]
#: The tiny model of properties/conftest.py (same sizes; the mutants depend only on the declarations).
TINY = dict(image_size=32, encoder_fields=2, latent_fields=4, projection_points=8, projection_hidden=8,
            decoder_hidden_vectors=8, decoder_hidden_tensors=1)


def test_every_stage_admits_its_subgroup_mutants():
    from eqhand.registry import build_model

    torch.manual_seed(0)
    model = build_model("emlp", "small", **TINY).eval()
    kinds = {name: {m.kind.name for m in mutants_for(stage, type(stage).__name__)} for name, stage in model.stages.items()}
    assert {"fibre-pair-swap", "fibre-x5", "fibre-reverse", "image-stride"} <= kinds["encoder"]
    assert {"vector-freq5", "vector-tanh", "vector-bias"} <= kinds["vector_map"]
    assert "vector-freq9" not in kinds["vector_map"]  # = frequency 1 on C8: an equivalent mutant
    assert {"vector-freq9", "scalar-from-x"} <= kinds["projection"]
    assert {"point-fixed-rz", "point-tanh", "point-reflect-z"} <= kinds["decoder"]
    assert kinds["camera_frame"] == kinds["decoder"]


@pytest.mark.parametrize("mutant, suite", [
    ("Encoder/fibre-pair-swap", "properties/test_encoder.py"),
    ("VectorMap/vector-freq5", "properties/test_vector_map.py"),
    ("Decoder/point-fixed-rz", "properties/test_decoder.py"),
])
def test_the_stage_suite_kills_the_mutant(mutant, suite):
    r = run_one(mutant, [suite, "-k", "not negative_control"], cwd=ROOT)  # a kill by a test of the model
    assert r["mutated_calls"] > 0, (r, r["output_tail"])
    assert r["status"] == "killed", r
