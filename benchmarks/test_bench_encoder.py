"""The C8 encoder for inference: escnn's live module against its plain-torch ``export()``.

Eval-mode forward pass under ``torch.no_grad()``, float32, at batch 1 and 8, on the two encoder
presets at their image sizes: ``small`` (4 regular fields, 64 x 64, the CPU-training size) and
``paper`` (8 regular fields, 256 x 256). The exported module folds each BatchNorm into its
convolution and runs channels-last (``Encoder.export(fast=True)``, the default); escnn's plain
export (``fast=False``) is timed beside them. The same rounds and warm-ups on every side, rounds
interleaved (:func:`bench_record.side_by_side`), the pinned thread count. The exported module
computes the same function (checked here to 1e-5 of the output's scale).

Recorded: the speed-up of the export over the live module (best CPU time of each side; the
wall-clock ratio too), and each side's roofline fraction (:meth:`bench_record.BenchRecord.roofline`:
FLOPs counted by ``FlopCounterMode`` on the exported module, the least bytes are the parameters and
the images read and the feature maps written once). Target (issue 23): the exported encoder at 50 %
of its roofline or better at batch 8 (batch 1 is recorded: one small image cannot fill the core).
No side above its roofline. (The former 3x target is retired: docs/PERFORMANCE.md.)
"""

from __future__ import annotations

import pytest
import torch
from bench_record import side_by_side
from torch.utils.flop_counter import FlopCounterMode

from eqhand.model import model_config
from eqhand.stages.encoder import Encoder

ROOFLINE_GOAL = 0.50
TARGET_BATCHES = (8,)
CASES = [("small", 64, 1), ("small", 64, 8), ("paper", 256, 1), ("paper", 256, 8)]


@pytest.fixture(scope="module", params=["small", "paper"])
def encoders(request):
    cfg = model_config(request.param)
    torch.manual_seed(0)
    live = Encoder(cfg.encoder_fields, cfg.latent_fields, num_blocks=cfg.num_blocks, kernel_size=cfg.kernel_size)
    with torch.no_grad():  # non-trivial BatchNorm statistics, so that folding them is exercised
        for m in live.modules():
            if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
                m.running_mean.uniform_(-0.1, 0.1, generator=torch.Generator().manual_seed(1))
                m.running_var.uniform_(0.5, 1.5, generator=torch.Generator().manual_seed(2))
    live.eval()
    return request.param, cfg, live, live.export(), live.export(fast=False)


@pytest.mark.parametrize("batch", [1, 8])
def test_exported_vs_live(encoders, batch, roofline, capsys):
    bench_record = roofline
    preset, cfg, live, exported, plain = encoders
    size = cfg.image_size
    x = torch.rand(batch, 3, size, size, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        ref = live(x).tensor
        err = ((exported(x) - ref).abs().max() / ref.abs().max()).item()
        rounds, warmup = (3, 1) if size >= 256 else (10, 2)
        t = side_by_side({"live": lambda: live(x), "exported": lambda: exported(x), "plain": lambda: plain(x)},
                         rounds=rounds, warmup=warmup)
        with FlopCounterMode(display=False) as counter:
            out = exported(x)
    flops = int(counter.get_total_flops())
    min_bytes = 4 * (sum(p.numel() for p in live.parameters()) + x.numel() + out.numel())
    speedup = t["live"].cpu_min_s / t["exported"].cpu_min_s
    roof = bench_record.roofline(flops, min_bytes, t["exported"].cpu_min_s)
    live_roof = bench_record.roofline(flops, min_bytes, t["live"].cpu_min_s)
    key = f"{preset}-{size}px-b{batch}"
    entry = bench_record.add("encoder_export", key, {
        "preset": preset, "fields": cfg.encoder_fields, "image_size": size, "batch": batch,
        "live_min_s": t["live"].min_s, "live_median_s": t["live"].median_s,
        "exported_min_s": t["exported"].min_s, "exported_median_s": t["exported"].median_s,
        "plain_export_min_s": t["plain"].min_s,
        "live_cpu_min_s": t["live"].cpu_min_s, "exported_cpu_min_s": t["exported"].cpu_min_s,
        "plain_export_cpu_min_s": t["plain"].cpu_min_s,
        "speedup": speedup, "speedup_wall": t["live"].min_s / t["exported"].min_s,
        "speedup_plain_export": t["live"].cpu_min_s / t["plain"].cpu_min_s,
        "max_rel_error": err, "rounds": rounds, "warmup_rounds": warmup, "threads": torch.get_num_threads(),
        **roof, "live_roofline_fraction": live_roof["roofline_fraction"],
    })
    frac = entry["roofline_fraction"] or 0.0
    met = True
    if batch in TARGET_BATCHES:
        met = bench_record.target(f"encoder exported, {key}: fraction of its roofline", frac, ROOFLINE_GOAL, unit="")
        entry.update(target=ROOFLINE_GOAL, met=met)
    with capsys.disabled():
        print(f"\n[encoder {key}] live {t['live'].cpu_min_s * 1e3:.1f} ms, exported {t['exported'].cpu_min_s * 1e3:.1f} ms"
              f" (escnn's plain export {t['plain'].cpu_min_s * 1e3:.1f} ms) best CPU time: {speedup:.2f}x"
              f" (wall {t['live'].min_s / t['exported'].min_s:.2f}x); {flops / 1e9:.3f} GFLOP; roofline: exported"
              f" {100 * frac:.0f}%, live {100 * (live_roof['roofline_fraction'] or 0):.0f}%; max rel. error {err:.1e}")
    assert err < 1e-5, f"the exported encoder differs from the live one by {err:.2e} (relative)"
    assert frac <= 1.0, f"{key}: {100 * frac:.0f}% of the roofline: the measured peak is wrong"
    assert met, f"{key}: exported encoder at {100 * frac:.0f}% of its roofline, expected >= {100 * ROOFLINE_GOAL:.0f}%"
