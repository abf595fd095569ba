"""Each model's training step, float32 against bfloat16 autocast, and its roofline fraction (``make bench``).

* ``training_steps``: one optimiser step of each model as the demo trains it (the ``cpu``
  schedule: the ``small`` sizes with the schedule's model settings, 64 x 64 images, batch 16, Adam,
  the paper's loss ``L_v + 10 L_l``): forward, loss, backward, Adam. Two sides, interleaved round
  by round in this process (:func:`bench_record.side_by_side`): ``fp32``, and ``bf16`` (the forward
  pass under ``torch.autocast("cpu", bfloat16)`` through :func:`eqhand.precision.autocast`, the
  prediction cast to float32 before the loss, float32 weights and Adam state: what
  ``eqhand train --precision bf16`` runs). FLOPs are counted with
  ``torch.utils.flop_counter.FlopCounterMode`` over forward + loss + backward (Adam's elementwise
  work is not counted: the count is a lower bound); the least bytes a step must move are each
  parameter read by the forward pass, its gradient written, Adam's read of parameter, gradient and
  both moments and its write of parameter and moments (9 x 4 bytes per parameter), plus the images
  and target meshes read once. Roofline fraction: :meth:`bench_record.BenchRecord.roofline`.
  No float32 step may exceed the roofline (a step above the measured peak means the peak is wrong).
* Per stage: forward and backward time of each stage run on its own (the stage's input detached
  and requiring grad), the table of docs/PERFORMANCE.md; the encoder's forward + backward also as a
  roofline fraction (target: the EMLP's C8 encoder at 50 % or better).
* ``emlp.decoder``: the small EMLP's decoder alone, forward + backward at batch 16 (recorded; the
  paper-size decoders' target is in test_bench_emlp.py).

Rates use the best process-CPU time of a round (one thread: the work done; on the shared machine
the wall clock adds the wait for a core); the wall-clock times are recorded beside them.
"""

from __future__ import annotations

import time

import pytest
import torch
from bench_record import side_by_side
from torch.utils.flop_counter import FlopCounterMode

from eqhand.precision import autocast

BATCH, SIZE = 16, 64
ROUNDS, WARMUP = 10, 2
ROOFLINE_GOAL = 0.50  # the EMLP encoder's training forward + backward (issue 23)
BYTES_PER_PARAMETER_STEP = 9 * 4  # forward read, gradient write, Adam: read p, g, m, v; write p, m, v


def _rounds(fn, rounds: int = ROUNDS, warmup: int = WARMUP) -> list[float]:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(rounds):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return times


def _flops(fn) -> tuple[int, dict[str, int]]:
    with FlopCounterMode(display=False) as counter:
        fn()
    per_module = {k: int(sum(v.values())) for k, v in counter.get_flop_counts().items()}
    return int(counter.get_total_flops()), per_module


def _model(name: str):
    """The model the demo's ``cpu`` schedule trains (its size preset and model settings)."""
    from eqhand.presets import get_preset
    from eqhand.registry import build_model

    cfg = get_preset("cpu", name)
    torch.manual_seed(0)
    return build_model(name, cfg.model_preset, image_size=SIZE, **dict(cfg.model_overrides)).train()


def _parameters(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def _stages(name: str, model) -> list[tuple[str, torch.nn.Module]]:
    if name == "emlp":
        return list(model.stages.items())
    return [("encoder", model.encoder), ("reshaper", model.reshaper), ("decoder", model.decoder)]


def _detached(x):
    if hasattr(x, "tensor"):  # escnn GeometricTensor
        from escnn import nn as enn

        return enn.GeometricTensor(x.tensor.detach().requires_grad_(True), x.type)
    return x.detach().requires_grad_(True)


def _plain(x):
    return x.tensor if hasattr(x, "tensor") else x


def _stage_profile(name: str, model, x: torch.Tensor) -> dict[str, dict[str, float]]:
    """Best forward and backward CPU time of every stage run alone (input detached)."""
    out: dict[str, dict[str, float]] = {}
    inp = x
    for sname, stage in _stages(name, model):
        with torch.no_grad():
            nxt = stage(inp)
        grad = torch.randn_like(_plain(nxt))
        fwd, bwd = [], []
        for i in range(ROUNDS // 2 + WARMUP):
            xi = inp if sname == "encoder" else _detached(inp)
            t0 = time.process_time()
            y = _plain(stage(xi))
            t1 = time.process_time()
            y.backward(grad)
            t2 = time.process_time()
            if i >= WARMUP:
                fwd.append(t1 - t0)
                bwd.append(t2 - t1)
        out[sname] = {"forward_s": min(fwd), "backward_s": min(bwd),
                      "io_bytes": 4 * (_plain(inp).numel() + _plain(nxt).numel()), "parameters": _parameters(stage)}
        inp = nxt
    return out


@pytest.fixture(scope="module")
def mesh_loss():
    from eqhand.losses import MeshLoss
    from eqhand.hand.mesh import template_mesh

    return MeshLoss(template_mesh().neighbours, lambda_v=1.0, lambda_l=10.0)


def _under_roofline(entry: dict, label: str) -> None:
    frac = entry.get("roofline_fraction")
    assert frac is None or frac <= 1.0, (
        f"{label}: {100 * frac:.0f}% of the roofline: a kernel above the measured peak means the peak is "
        f"wrong (expected <= 100%); see benchmarks/roofline.py")


@pytest.mark.parametrize("name", ["emlp", "mlp", "gnn"])
def test_training_step(roofline, mesh_loss, name):
    rec = roofline
    model = _model(name)
    g = torch.Generator().manual_seed(0)
    x = torch.rand(BATCH, 3, SIZE, SIZE, generator=g)
    target = 50.0 * torch.randn(BATCH, 954, 3, generator=g)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)

    def forward_backward(precision: str = "fp32") -> None:
        with autocast(precision):
            pred = model(x)
        loss = mesh_loss(pred.float(), target, laplacian_weight=10.0)["total"]
        opt.zero_grad(set_to_none=True)
        loss.backward()

    def step(precision: str) -> None:
        forward_backward(precision)
        opt.step()

    flops, per_module = _flops(forward_backward)
    opt.zero_grad(set_to_none=True)
    t = side_by_side({"fp32": lambda: step("fp32")}, rounds=ROUNDS, warmup=WARMUP)
    best, median = t["fp32"].cpu_min_s, t["fp32"].cpu_median_s
    pair = side_by_side({"fp32": lambda: step("fp32"), "bf16": lambda: step("bf16")}, rounds=_bf16_rounds(),
                        warmup=1)
    params = _parameters(model)
    min_bytes = BYTES_PER_PARAMETER_STEP * params + 4 * (x.numel() + target.numel())
    stages = _stage_profile(name, model, x)
    with torch.no_grad():
        pred = model(x)
    leaf = pred.detach().requires_grad_(True)
    lf = _rounds(lambda: mesh_loss(leaf, target, laplacian_weight=10.0)["total"], rounds=5, warmup=1)
    lfb = _rounds(lambda: mesh_loss(leaf, target, laplacian_weight=10.0)["total"].backward(), rounds=5, warmup=1)
    stages["loss"] = {"forward_s": min(lf), "backward_s": max(0.0, min(lfb) - min(lf))}
    stages["adam"] = {"forward_s": min(_rounds(opt.step, rounds=5, warmup=1)), "backward_s": 0.0}
    for sname, st in stages.items():
        st["flops"] = _stage_flops(per_module, model, name, sname)
        if "parameters" in st:
            st.update(rec.roofline(st["flops"], 2 * 4 * st["parameters"] + st["io_bytes"],
                                   st["forward_s"] + st["backward_s"]))
    b16, f32 = pair["bf16"], pair["fp32"]
    entry = rec.add("training_steps", name, {
        "preset": "cpu", "batch": BATCH, "image_size": SIZE, "step_min_s": t["fp32"].min_s,
        "step_median_s": t["fp32"].median_s, "step_cpu_min_s": best, "step_cpu_median_s": median,
        "rounds": ROUNDS, "warmup_rounds": WARMUP, "threads": torch.get_num_threads(),
        "gflops": flops / best / 1e9, "stages": stages, "parameters": params,
        **rec.roofline(flops, min_bytes, best),
        "bf16": {"step_cpu_min_s": b16.cpu_min_s, "step_cpu_median_s": b16.cpu_median_s, "step_min_s": b16.min_s,
                 "step_median_s": b16.median_s, "fp32_step_cpu_min_s": f32.cpu_min_s, "rounds": _bf16_rounds(),
                 "native": _bf16_native(), "speedup": f32.cpu_min_s / b16.cpu_min_s,
                 "gflops": flops / b16.cpu_min_s / 1e9, **rec.roofline(flops, min_bytes, b16.cpu_min_s, bf16=True)},
    })
    _note(rec, entry, f"{name} training step")
    _under_roofline(entry, f"{name} training step")
    enc = stages["encoder"]
    if name == "emlp":
        met = rec.target("EMLP encoder training forward + backward: fraction of its roofline",
                         enc["roofline_fraction"] or 0.0, ROOFLINE_GOAL, unit="")
        assert met, (f"EMLP encoder forward + backward at {100 * (enc['roofline_fraction'] or 0):.0f}% of its "
                     f"roofline, goal {100 * ROOFLINE_GOAL:.0f}%")


def _bf16_native() -> bool:
    from eqhand.precision import cpu_bf16

    return cpu_bf16()[0]


def _bf16_rounds() -> int:
    """Rounds of the interleaved fp32 / bf16 pair: ROUNDS, or 3 where bf16 is emulated (measured on an
    AMD EPYC with AVX2: the EMLP's bf16 step takes about a minute, 33x its float32 step)."""
    return ROUNDS if _bf16_native() else 3


def _stage_flops(per_module: dict[str, int], model, name: str, stage: str) -> int | None:
    """FLOPs FlopCounterMode attributed to a stage (module names ``<ModelClass>.<path>``)."""
    path = f"stages.{stage}" if name == "emlp" else stage
    return per_module.get(f"{type(model).__name__}.{path}")


def test_emlp_decoder_step(roofline):
    """The small EMLP's decoder stage alone: forward + backward at batch 16 (its points in)."""
    rec = roofline
    model = _model("emlp")
    dec = model.decoder
    g = torch.Generator().manual_seed(0)
    pts = torch.randn(BATCH, dec.in_points, 3, generator=g)

    def fb() -> None:
        dec.zero_grad(set_to_none=True)
        dec(pts).square().mean().backward()

    flops, _ = _flops(fb)
    t = side_by_side({"step": fb}, rounds=30, warmup=3)["step"]
    best = t.cpu_min_s
    min_bytes = 2 * 4 * _parameters(dec) + 4 * (pts.numel() + BATCH * 954 * 3)
    entry = rec.add("training_steps", "emlp.decoder", {
        "preset": "cpu (small decoder alone)", "batch": BATCH, "image_size": None, "step_min_s": t.min_s,
        "step_median_s": t.median_s, "step_cpu_min_s": best, "step_cpu_median_s": t.cpu_median_s, "rounds": 30,
        "warmup_rounds": 3, "threads": torch.get_num_threads(), "gflops": flops / best / 1e9,
        **rec.roofline(flops, min_bytes, best),
    })
    _note(rec, entry, "small EMLP decoder")
    _under_roofline(entry, "small EMLP decoder")


def _note(rec, entry: dict, label: str) -> None:
    frac = entry.get("roofline_fraction")
    b = entry.get("bf16") or {}
    bf = (f"; bf16 autocast {b['step_cpu_min_s'] * 1e3:.1f} ms ({b['speedup']:.2f}x)" if b else "")
    print(f"\n{label}: best {entry['step_cpu_min_s'] * 1e3:.1f} ms CPU ({entry['step_min_s'] * 1e3:.1f} ms wall), "
          f"{(entry['flops'] or 0) / 1e9:.3f} GFLOP, {entry['gflops']:.1f} GFLOP/s, "
          f"{'-' if frac is None else f'{100 * frac:.0f}%'} of its roofline ({entry.get('bound')}-bound){bf}")
