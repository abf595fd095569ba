"""The C8 encoder for inference: escnn's live modules vs their plain-torch ``export()``.

Eval-mode forward pass at batch 8, float32, on the two encoder presets: ``small`` (4 regular
fields, 64x64, the CPU-training size) and ``paper`` (8 regular fields, 256x256). Run with
``make bench`` or ``.venv/bin/python -m pytest benchmarks/test_bench_encoder.py --benchmark-enable
--benchmark-only``; compare the ``live`` and ``exported`` means of the same preset (same machine,
same run). The exported module computes the same function (checked here to 1e-4 relative).
"""

from __future__ import annotations

import pytest
import torch

from eqhand.model import model_config
from eqhand.stages.encoder import Encoder

BATCH = 8
PRESETS = {"small": model_config("small"), "paper": model_config("paper")}


@pytest.fixture(scope="module", params=sorted(PRESETS))
def encoders(request):
    cfg = PRESETS[request.param]
    torch.manual_seed(0)
    live = Encoder(cfg.encoder_fields, cfg.latent_fields, num_blocks=cfg.num_blocks, kernel_size=cfg.kernel_size).eval()
    exported = live.export()
    x = torch.rand(BATCH, 3, cfg.image_size, cfg.image_size, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        a, b = live(x).tensor, exported(x)
    assert ((a - b).norm() / a.norm()).item() < 1e-4
    return request.param, live, exported, x


def _run(benchmark, fn, x, label: str, preset: str) -> None:
    benchmark.group = f"encoder {preset} (batch {BATCH}, {x.shape[-1]}px)"
    benchmark.extra_info.update(preset=preset, kind=label, threads=torch.get_num_threads(), batch=BATCH)
    rounds = 3 if preset == "paper" else 10
    with torch.no_grad():
        benchmark.pedantic(fn, args=(x,), rounds=rounds, iterations=1, warmup_rounds=1)


def test_live_encoder(benchmark, encoders):
    preset, live, _, x = encoders
    _run(benchmark, lambda t: live(t).tensor, x, "live", preset)


def test_exported_encoder(benchmark, encoders):
    preset, _, exported, x = encoders
    _run(benchmark, exported, x, "exported", preset)
