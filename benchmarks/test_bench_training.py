"""The machine's ceiling and each model's training step against it (``make bench``).

* ``ceiling``: float32 matmul ``n x n @ n x n`` (n = 1024) GFLOP/s on the pinned threads.
* ``training_steps``: one optimiser step of each model at the ``cpu`` preset (the ``small`` sizes,
  64 x 64 images, batch 16, Adam, the paper's loss ``L_v + 10 L_l``): forward, loss, backward,
  Adam. FLOPs are counted with ``torch.utils.flop_counter.FlopCounterMode`` over forward + loss +
  backward (Adam's elementwise work is not counted), GFLOP/s = FLOPs / best step time, and the
  fraction of the ceiling is printed. Per stage: forward and backward time of each stage run on
  its own (the stage's input detached and requiring grad), the table of docs/PERFORMANCE.md.
* ``emlp.decoder``: the small EMLP's decoder alone, forward + backward at batch 16.

Both sides of every ratio are measured in this one run with the same rounds and threads. Rates use
the best process-CPU time of a round (one thread: the work done; on the shared machine the wall
clock adds the wait for a core); the wall-clock times are recorded beside them.
"""

from __future__ import annotations

import time

import pytest
import torch
from bench_record import side_by_side
from torch.utils.flop_counter import FlopCounterMode

BATCH, SIZE = 16, 64
MATMUL_N = 1024
ROUNDS, WARMUP = 10, 2
CEILING_GOAL = 0.30  # of the matmul ceiling, for the EMLP decoder and the MLP (issue 13)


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


def test_matmul_ceiling(bench_record):
    g = torch.Generator().manual_seed(0)
    a = torch.randn(MATMUL_N, MATMUL_N, generator=g)
    b = torch.randn(MATMUL_N, MATMUL_N, generator=g)
    rounds, warmup = 20, 3
    t = side_by_side({"mm": lambda: torch.mm(a, b)}, rounds=rounds, warmup=warmup)["mm"]
    flop = 2 * MATMUL_N**3
    gflops = flop / t.cpu_min_s / 1e9
    bench_record.sections["ceiling"] = {
        "kind": "float32 matmul", "n": MATMUL_N, "gflops": gflops, "gflops_wall": flop / t.min_s / 1e9,
        "median_gflops": flop / t.cpu_median_s / 1e9, "min_s": t.min_s, "cpu_min_s": t.cpu_min_s,
        "median_s": t.median_s, "rounds": rounds, "warmup_rounds": warmup, "threads": torch.get_num_threads(),
    }
    print(f"\nceiling: float32 matmul {MATMUL_N}^3 on {torch.get_num_threads()} thread(s): {gflops:.1f} GFLOP/s "
          f"(best CPU time; wall {flop / t.min_s / 1e9:.1f})")
    assert gflops > 0


def _matmul_gflops(rounds: int = 10) -> float:
    """Best float32 matmul GFLOP/s right now (measured beside each step: the load changes)."""
    a, b = torch.randn(MATMUL_N, MATMUL_N), torch.randn(MATMUL_N, MATMUL_N)
    t = side_by_side({"mm": lambda: torch.mm(a, b)}, rounds=rounds, warmup=2)["mm"]
    return 2 * MATMUL_N**3 / t.cpu_min_s / 1e9


def _model(name: str):
    from eqhand.registry import build_model

    torch.manual_seed(0)
    return build_model(name, "small", image_size=SIZE).train()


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
        out[sname] = {"forward_s": min(fwd), "backward_s": min(bwd)}
        inp = nxt
    return out


@pytest.fixture(scope="module")
def mesh_loss():
    from eqhand.losses import MeshLoss
    from eqhand.hand.mesh import template_mesh

    return MeshLoss(template_mesh().neighbours, lambda_v=1.0, lambda_l=10.0)


@pytest.mark.parametrize("name", ["emlp", "mlp", "gnn"])
def test_training_step(bench_record, mesh_loss, name):
    model = _model(name)
    g = torch.Generator().manual_seed(0)
    x = torch.rand(BATCH, 3, SIZE, SIZE, generator=g)
    target = 50.0 * torch.randn(BATCH, 954, 3, generator=g)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)

    def forward_backward() -> None:
        loss = mesh_loss(model(x), target, laplacian_weight=10.0)["total"]
        opt.zero_grad(set_to_none=True)
        loss.backward()

    def step() -> None:
        forward_backward()
        opt.step()

    flops, per_module = _flops(forward_backward)
    opt.zero_grad(set_to_none=True)
    local = _matmul_gflops()
    t = side_by_side({"step": step}, rounds=ROUNDS, warmup=WARMUP)["step"]
    best, median = t.cpu_min_s, t.cpu_median_s
    stages = _stage_profile(name, model, x)
    with torch.no_grad():
        pred = model(x)
    leaf = pred.detach().requires_grad_(True)
    lf = _rounds(lambda: mesh_loss(leaf, target, laplacian_weight=10.0)["total"], rounds=5, warmup=1)
    lfb = _rounds(lambda: mesh_loss(leaf, target, laplacian_weight=10.0)["total"].backward(), rounds=5, warmup=1)
    stages["loss"] = {"forward_s": min(lf), "backward_s": max(0.0, min(lfb) - min(lf))}
    stages["adam"] = {"forward_s": min(_rounds(opt.step, rounds=5, warmup=1)), "backward_s": 0.0}
    for sname in list(stages):
        stages[sname]["flops"] = _stage_flops(per_module, model, name, sname)
    entry = bench_record.add("training_steps", name, {
        "preset": "cpu", "batch": BATCH, "image_size": SIZE, "step_min_s": t.min_s, "step_median_s": t.median_s,
        "step_cpu_min_s": best, "step_cpu_median_s": median,
        "rounds": ROUNDS, "warmup_rounds": WARMUP, "threads": torch.get_num_threads(), "flops": flops,
        "gflops": flops / best / 1e9, "stages": stages,
        "parameters": sum(p.numel() for p in model.parameters()), "ceiling_local_gflops": local,
        "ceiling_fraction_local": flops / best / 1e9 / local,
    })
    _ceiling_note(bench_record, entry, f"{name} training step")
    if name == "mlp":
        _ceiling_target(bench_record, entry, "mlp training step")


def _stage_flops(per_module: dict[str, int], model, name: str, stage: str) -> int | None:
    """FLOPs FlopCounterMode attributed to a stage (module names ``<ModelClass>.<path>``)."""
    path = f"stages.{stage}" if name == "emlp" else stage
    return per_module.get(f"{type(model).__name__}.{path}")


def test_emlp_decoder_step(bench_record):
    """The small EMLP's decoder stage alone: forward + backward at batch 16 (its points in)."""
    model = _model("emlp")
    dec = model.decoder
    g = torch.Generator().manual_seed(0)
    pts = torch.randn(BATCH, dec.in_points, 3, generator=g)

    def fb() -> None:
        dec.zero_grad(set_to_none=True)
        dec(pts).square().mean().backward()

    flops, _ = _flops(fb)
    local = _matmul_gflops()
    t = side_by_side({"step": fb}, rounds=30, warmup=3)["step"]
    best = t.cpu_min_s
    entry = bench_record.add("training_steps", "emlp.decoder", {
        "preset": "cpu (small decoder alone)", "batch": BATCH, "image_size": None, "step_min_s": t.min_s,
        "step_median_s": t.median_s, "step_cpu_min_s": best, "step_cpu_median_s": t.cpu_median_s, "rounds": 30, "warmup_rounds": 3,
        "threads": torch.get_num_threads(), "flops": flops, "gflops": flops / best / 1e9,
        "ceiling_local_gflops": local, "ceiling_fraction_local": flops / best / 1e9 / local,
    })
    _ceiling_note(bench_record, entry, "small EMLP decoder")
    _ceiling_target(bench_record, entry, "small EMLP decoder step")


def _ceiling_note(rec, entry: dict, label: str) -> None:
    ceiling = rec.sections.get("ceiling", {}).get("gflops")
    entry["ceiling_fraction"] = entry["gflops"] / ceiling if ceiling else None
    frac = "" if not ceiling else f", {100 * entry['gflops'] / ceiling:.0f}% of the {ceiling:.0f} GFLOP/s ceiling"
    print(f"\n{label}: best {entry['step_cpu_min_s'] * 1e3:.1f} ms CPU ({entry['step_min_s'] * 1e3:.1f} ms wall), "
          f"{entry['flops'] / 1e9:.3f} GFLOP, {entry['gflops']:.1f} GFLOP/s{frac}")


def _ceiling_target(rec, entry: dict, label: str) -> None:
    if entry.get("ceiling_fraction") is None:
        pytest.skip("no ceiling measured in this session (run test_matmul_ceiling first)")
    met = rec.target(f"{label}: fraction of the matmul ceiling", entry["ceiling_fraction"], CEILING_GOAL, unit="")
    assert met, f"{label}: {100 * entry['ceiling_fraction']:.0f}% of the matmul ceiling, goal {100 * CEILING_GOAL:.0f}%"
