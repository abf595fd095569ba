"""The demo's exact-input checks: trained models on hands rendered at every angle."""

from __future__ import annotations

import copy
import shutil
from pathlib import Path

import pytest
import torch

FIXTURE = Path(__file__).resolve().parents[3] / "properties" / "data" / "emlp-cpu-trained.pt"


def test_rendered_hand_checks_pass_a_trained_emlp_and_fail_a_fibre_mutant(tmp_path, monkeypatch):
    import eqhand.inference as inference
    from eqhand.apps import demo

    run = tmp_path / "emlp"
    run.mkdir()
    shutil.copy(FIXTURE, run / "latest.pt")
    monkeypatch.setattr(demo, "RENDERED_HANDS", (0,))
    checks, curves = demo._rendered_hand_checks({"emlp": {"run_dir": str(run), "label": "EMLP", "model": "emlp"}})
    (check,), (curve,) = checks, curves
    assert check["status"] == "passed" and check["expected"] == "passed", check
    angles, errs = curve["angles_deg"], curve["rel_error"]
    assert angles[0] == 0 and angles[-1] == 360 and len(errs) == len(angles) == 25
    assert max(errs[angles.index(a)] for a in (0, 90, 180, 270, 360)) < 1e-4  # exact: pixel permutations
    assert 1e-3 < errs[angles.index(45)] < 0.5  # measured 0.092 on hand 0 (the model's own discretisation)
    assert "rendered at each angle" in curve["inputs"] and curve["test"] == "eqhand.apps.demo"

    # negative control: the same model with its encoder's fibres in the x5 order (exact at the
    # quarter turns, wrong at 45 degrees), labelled as a baseline: the check fails, as expected
    real = inference.model_from_checkpoint

    def mutated(*args, **kwargs):
        model, ck = real(*args, **kwargs)
        broken = copy.deepcopy(model)
        n = broken.encoder.out_type.size
        idx = torch.tensor([8 * f + (5 * j) % 8 for f in range(n // 8) for j in range(8)])
        broken.encoder.register_forward_hook(lambda m, i, out: type(out)(out.tensor[:, idx], out.type))
        return broken, ck

    monkeypatch.setattr(inference, "model_from_checkpoint", mutated)
    (bad,), (bad_curve,) = demo._rendered_hand_checks({"mlp": {"run_dir": str(run), "label": "MLP", "model": "mlp"}})
    assert bad["status"] == "failed" and bad["expected"] == "failed", bad
    assert bad_curve["rel_error"][angles.index(45)] > 0.5
    assert max(bad_curve["rel_error"][angles.index(a)] for a in (90, 180, 270)) < 1e-4


def test_merge_results_replaces_the_demo_curves_and_keeps_others(tmp_path):
    import json

    from eqhand.apps.demo import _merge_results

    path = tmp_path / "results.json"
    path.write_text(json.dumps({"schema": "eqcheck.results/1", "checks": [],
                                "curves": [{"name": "suite", "test": "properties"}, {"name": "old", "test": "eqhand.apps.demo"}]}))
    merged = _merge_results(path, {}, [], [], [{"name": "new", "test": "eqhand.apps.demo"}])
    assert [c["name"] for c in merged["curves"]] == ["suite", "new"]
