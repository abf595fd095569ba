"""eqhand's torch-native EMLP stages against emlp.nn.pytorch.EMLP with the same reps, side by side.

Configurations (the authors' public code, and this project's 3-layer decoder default):

* ``projection``: ``256 V -> 318 V + 318 scalars``, SO(2), hidden ``512 V``, 2 layers;
* ``decoder2``: ``318 V -> 954 V``, SO(3), hidden ``318 V + 10 V^2``, 2 layers;
* ``decoder3``: the same with 3 layers (``eqhand.stages.Decoder``'s default).

Measured: forward+backward at batch 8 in float32 (``loss = f(x).square().mean(); loss.backward()``),
eqhand in this process and emlp.nn.pytorch in a subprocess (``benchmarks/emlp_reference.py``: it
cannot run after escnn has been imported), one after the other so that they never compete for
the cores; and construction with a warm basis cache. Both sides get the same number of timed
rounds and warm-up rounds (``EQHAND_BENCH_EMLP_STEPS``, default 10, and 2 warm-ups). The speed-up
over emlp.nn.pytorch is recorded (best process-CPU time of each side; one thread each: the work
done; on the shared machine the wall clock adds the wait for a core, so the wall-clock ratio is
recorded beside it). Targets: the decoders' step at 50 % of its roofline or better
(:meth:`bench_record.BenchRecord.roofline`; the least bytes a step moves: every coefficient read
once and its gradient written once, the input read and the output written: 8 bytes per parameter
plus the activations at the ends), no step above its roofline, and construction under 5 s. (The
former 100x target is retired: docs/PERFORMANCE.md.) ``make bench`` runs this
file; the emlp side alone takes minutes (its build solves the constraints of the full reps: 50-75 s
per model on an idle machine).
Set ``EQHAND_BENCH_EMLP_STEPS`` to change the number of steps timed on each side (default 10), and
``EQHAND_BENCH_EMLP_JSON`` to a file to keep the emlp figures there (written when missing, read
when present: iterate on eqhand without rebuilding emlp; delete it to measure side by side again).

Threads: both sides run with the same number of CPU threads, ``EQHAND_BENCH_THREADS`` (default 1;
``0`` keeps each library's default; ``benchmarks/conftest.py`` pins this process). The default is
one thread because the CI machine's 2 cores are shared: on an oversubscribed machine OpenMP's
spin-waiting makes 2-thread timings meaningless (measured here under load: the decoder step took
41 ms on 1 thread and 188 ms on 2).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from bench_record import side_by_side
from torch.utils.flop_counter import FlopCounterMode

from eqhand.nn import count_parameters
from eqhand.stages.decoder import Decoder
from eqhand.stages.projection import Projection3D

HERE = Path(__file__).resolve().parent
BATCH = 8
ROOFLINE_GOAL = 0.50  # the decoders' step (issue 23)
ROOFLINE_TARGETS = ("decoder2", "decoder3")
STEPS = int(os.environ.get("EQHAND_BENCH_EMLP_STEPS", "10"))
WARMUP = 2
MAX_BUILD_S = 5.0

CONFIGS = {
    "projection": (lambda: Projection3D(256, 318, hidden=512, num_layers=2), (BATCH, 256, 2)),
    "decoder2": (lambda: Decoder(318, 954, hidden_vectors=318, hidden_tensors=10, num_layers=2), (BATCH, 318, 3)),
    "decoder3": (lambda: Decoder(318, 954, hidden_vectors=318, hidden_tensors=10, num_layers=3), (BATCH, 318, 3)),
}


THREADS = int(os.environ.get("EQHAND_BENCH_THREADS", "1"))


@pytest.fixture(scope="module")
def emlp_reference(tmp_path_factory) -> dict:
    """emlp.nn.pytorch's build and step times for every configuration (one subprocess)."""
    keep = os.environ.get("EQHAND_BENCH_EMLP_JSON")
    if keep and Path(keep).is_file():
        saved = json.loads(Path(keep).read_text())
        same = all(saved[c].get("threads_requested") == THREADS and len(saved[c]["steps_s"]) == STEPS
                   and saved[c].get("warmup_rounds") == WARMUP and "steps_cpu_s" in saved[c] for c in CONFIGS if c in saved)
        if set(CONFIGS) <= set(saved) and same:
            return saved
    out = Path(keep) if keep else tmp_path_factory.mktemp("emlp") / "reference.json"
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    env["JAX_ENABLE_X64"] = "0"
    if THREADS > 0:  # torch (OpenMP / MKL) and jax (XLA's CPU thread pool) on THREADS threads
        env.update(OMP_NUM_THREADS=str(THREADS), MKL_NUM_THREADS=str(THREADS))
        env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " --xla_cpu_multi_thread_eigen=false"
                            f" intra_op_parallelism_threads={THREADS}").strip()
    cmd = [sys.executable, str(HERE / "emlp_reference.py"), "--configs", *CONFIGS, "--steps", str(STEPS),
           "--warmup", str(WARMUP), "--out", str(out)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=3600)
    if proc.returncode != 0:
        pytest.fail(f"emlp_reference.py failed (exit {proc.returncode}):\n{proc.stderr[-4000:]}")
    result = json.loads(out.read_text())
    for entry in result.values():
        entry["threads_requested"] = THREADS
    out.write_text(json.dumps(result, indent=2))
    return result


def _step(model: torch.nn.Module, x: torch.Tensor):
    def step() -> None:
        model.zero_grad(set_to_none=True)
        model(x).square().mean().backward()

    return step


@pytest.mark.parametrize("config", list(CONFIGS))
def test_step_vs_emlp_nn_pytorch(config, emlp_reference, roofline, capsys):
    bench_record = roofline
    make, shape = CONFIGS[config]
    torch.manual_seed(0)
    model = make()
    x = torch.randn(*shape)
    step = _step(model, x)
    with FlopCounterMode(display=False) as counter:
        step()
    ours = side_by_side({"eqhand": step}, rounds=STEPS, warmup=WARMUP)["eqhand"]
    ref = emlp_reference[config]
    ref_cpu, ref_wall = min(ref["steps_cpu_s"]), min(ref["steps_s"])
    count = count_parameters(model)
    speedup = ref_cpu / ours.cpu_min_s  # best round of each side, process CPU time (one thread each)
    speedup_wall = ref_wall / ours.min_s
    speedup_median = ref["step_s"] / ours.median_s
    flops = int(counter.get_total_flops())
    with torch.no_grad():
        y = model(x)
    min_bytes = 2 * 4 * sum(p.numel() for p in model.parameters()) + 4 * (x.numel() + y.numel())
    roof = bench_record.roofline(flops, min_bytes, ours.cpu_min_s)
    entry = bench_record.add("emlp_vs_reference", config, {
        "reps": list(ref["reps"]), "batch": BATCH,
        "eqhand_min_s": ours.min_s, "eqhand_median_s": ours.median_s, "eqhand_cpu_min_s": ours.cpu_min_s,
        "emlp_min_s": ref_wall, "emlp_median_s": ref["step_s"], "emlp_cpu_min_s": ref_cpu,
        "speedup": speedup, "speedup_wall": speedup_wall, "speedup_median": speedup_median,
        "rounds": STEPS, "warmup_rounds": WARMUP, "threads": torch.get_num_threads(),
        "emlp_threads": ref["torch_threads"], "emlp_build_s": ref["build_s"],
        "eqhand_flops": flops, "eqhand_gflops": flops / ours.cpu_min_s / 1e9, **roof,
    })
    frac = entry["roofline_fraction"]
    met = True
    if config in ROOFLINE_TARGETS:
        met = bench_record.target(f"EMLP {config} step: fraction of its roofline", frac or 0.0, ROOFLINE_GOAL, unit="")
        entry.update(target=ROOFLINE_GOAL, met=met)
    message = (
        f"\n[{config}] forward+backward, batch 8, best of {STEPS} after {WARMUP} warm-ups on both sides: eqhand"
        f" {ours.cpu_min_s * 1e3:.2f} ms CPU ({ours.min_s * 1e3:.2f} ms wall) vs emlp.nn.pytorch {ref_cpu * 1e3:.0f} ms"
        f" CPU ({ref_wall * 1e3:.0f} ms wall): {speedup:.0f}x faster (wall {speedup_wall:.0f}x, medians"
        f" {speedup_median:.0f}x; threads: eqhand {torch.get_num_threads()}, emlp"
        f" {ref['torch_threads']}); eqhand {flops / 1e9:.3f} GFLOP and at least {min_bytes / 1e6:.1f} MB per step,"
        f" {flops / ours.cpu_min_s / 1e9:.1f} GFLOP/s, {'-' if frac is None else f'{100 * frac:.0f}%'} of its roofline"
        f" ({entry['bound']}-bound{'; target 50%' if config in ROOFLINE_TARGETS else ''})\n"
        f"[{config}] build: emlp.nn.pytorch {ref['build_s']:.1f} s (eqhand: see test_build_with_warm_cache)\n"
        f"[{config}] parameters: {count}; emlp.nn.pytorch stored {ref['stored_params'] / 1e6:.3f} M"
    )
    with capsys.disabled():
        print(message)
    assert ref["stored_params"] == count.dense_emlp, "dense-storage count disagrees with emlp.nn.pytorch"
    assert frac is None or frac <= 1.0, f"{config}: {100 * frac:.0f}% of the roofline: the measured peak is wrong"
    assert met, f"{config}: {100 * (frac or 0):.0f}% of its roofline, expected >= {100 * ROOFLINE_GOAL:.0f}%"


@pytest.mark.parametrize("config", list(CONFIGS))
def test_build_with_warm_cache(benchmark, config, capsys):
    make, _ = CONFIGS[config]
    make()  # fills the disk cache (and this process's memo) if needed
    benchmark.group = "construction, warm cache"
    benchmark.pedantic(make, rounds=3, iterations=1)
    median = benchmark.stats.stats.median
    with capsys.disabled():
        print(f"\n[{config}] eqhand construction with a warm cache: {median:.3f} s (target < {MAX_BUILD_S} s)")
    assert median < MAX_BUILD_S


def test_build_in_a_fresh_process_with_warm_disk_cache(benchmark, capsys):
    """Construction in a new process (imports included), reading the bases from the disk cache."""
    code = (
        f"import time, torch; torch.set_num_threads({THREADS or torch.get_num_threads()}); "
        "t0 = time.perf_counter()\n"
        "from eqhand.stages.decoder import Decoder\nfrom eqhand.stages.projection import Projection3D\n"
        "t1 = time.perf_counter(); Projection3D(256, 318, hidden=512); Decoder(318, 954, num_layers=3)\n"
        "t2 = time.perf_counter(); print(f'{t1 - t0:.3f} {t2 - t1:.3f}')\n"
    )

    def fresh_process() -> tuple[float, float]:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=600)
        imports_s, build_s = map(float, out.stdout.split())
        return imports_s, build_s

    fresh_process()  # the first run may fill the disk cache
    benchmark.group = "construction, warm cache"
    imports_s, build_s = benchmark.pedantic(fresh_process, rounds=1, iterations=1)
    with capsys.disabled():
        print(f"\nfresh process: imports {imports_s:.2f} s, then building both stages {build_s:.2f} s (warm disk cache)")
    assert build_s < MAX_BUILD_S
