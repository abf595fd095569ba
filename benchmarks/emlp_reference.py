"""Time emlp.nn.pytorch.EMLP (Finzi et al.) on the paper's 3D projection and decoder configurations.

Run by ``benchmarks/test_bench_emlp.py`` in a subprocess: emlp.nn.pytorch fails once escnn has
been imported in the same process (escnn's pymanopt switches jax to float64, and emlp's torch
bridge then mixes float32 and float64), so this script must never import escnn or eqhand.stages.

Usage::

    python benchmarks/emlp_reference.py --configs projection decoder2 --steps 10 --warmup 2 --out ref.json

Writes one JSON object ``{config: {"build_s", "step_s" (median), "steps_s" (all, wall),
"steps_cpu_s" (all, process CPU time), "warmup_rounds",
"stored_params", "reps"}}`` atomically to ``--out``. The benchmark gives eqhand the same number of
timed rounds and warm-up rounds. Forward+backward is the same as the in-process benchmark:
``loss = model(x).square().mean(); loss.backward()`` at batch 8, float32.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

os.environ.setdefault("JAX_ENABLE_X64", "0")

CONFIGS = {
    # name: (group, rep_in, rep_out, hidden, num_layers); reps written as emlp expressions
    "projection": ("SO(2)", "256*V", "318*V + 318*Scalar", "512*V", 2),
    "decoder2": ("SO(3)", "318*V", "954*V", "318*V + 10*V**2", 2),
    "decoder3": ("SO(3)", "318*V", "954*V", "318*V + 10*V**2", 3),
}
BATCH = 8


def build(name: str):
    from emlp.groups import SO
    from emlp.nn.pytorch import EMLP
    from emlp.reps import Scalar, V

    group, rin, rout, hidden, layers = CONFIGS[name]
    G = SO(int(group[3]))
    env = {"V": V, "Scalar": Scalar}
    return EMLP(eval(rin, env), eval(rout, env), G, ch=eval(hidden, env), num_layers=layers)


def time_config(name: str, steps: int, warmup: int = 2) -> dict:
    import torch

    if "escnn" in sys.modules:
        raise RuntimeError("emlp_reference must run without escnn imported (see the module docstring)")
    torch.manual_seed(0)
    t0 = time.perf_counter()
    model = build(name)
    build_s = time.perf_counter() - t0
    x = torch.randn(BATCH, model.rep_in.size())

    def step() -> None:
        model.zero_grad(set_to_none=True)
        model(x).square().mean().backward()

    for _ in range(max(1, warmup)):  # warm-up: jax compiles in the first
        step()
    times, cpu = [], []
    for _ in range(steps):
        t, c = time.perf_counter(), time.process_time()
        step()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return {
        "build_s": build_s,
        "step_s": statistics.median(times),
        "steps_s": times,
        "steps_cpu_s": cpu,
        "warmup_rounds": max(1, warmup),
        "stored_params": sum(p.numel() for p in model.parameters()),
        "reps": CONFIGS[name],
        "torch_threads": torch.get_num_threads(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    results = {}
    for name in args.configs:
        results[name] = time_config(name, args.steps, args.warmup)
        print(f"{name}: build {results[name]['build_s']:.1f} s, step {results[name]['step_s'] * 1e3:.0f} ms",
              file=sys.stderr, flush=True)
    folder = os.path.dirname(os.path.abspath(args.out))
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        json.dump(results, fh, indent=2)
    os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
