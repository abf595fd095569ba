"""Peak memory of ``eqhand predict`` on a 4000 px photo and of ``eqhand data synth``'s task stream
(issue 14: bounded resources).

* predict: peak RSS of a fresh process that predicts one image, 4000x4000 against 256x256 (a
  stand-in model, so only image reading, resizing and the overlay differ); the overlay must come
  out at most 1024 px a side. Before the fix the overlay was drawn at full size with 4x
  supersampling: 3 GB and 22 s at 4000 px (the issue's figure).
* synth: peak traced Python memory (tracemalloc) of ``generate_dataset``'s bookkeeping -- the task
  stream, the in-flight window and the streamed manifests -- for 10^5 against 10^3 hands, with the
  per-sample rendering replaced by a stub that returns the entries a real sample would. Memory
  must not grow with n (ratio near 1; the old task list and result dict grew linearly).

``python benchmarks/test_bench_memory.py predict SIDE`` is the child process of the predict case.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _peak_rss_mb() -> float:
    """This process's peak resident set (MB): ``VmHWM`` of /proc/self/status, the high-water mark of
    its own address space. Not ``ru_maxrss``: Linux carries that across ``exec`` from the process
    that spawned it, so a child of a large pytest process (a whole ``make bench``: 1.4 GB) reports
    its parent's peak (measured: 1379.4 MB for both the 4000 px and the 256 px child)."""
    try:
        status = Path("/proc/self/status").read_text()
        return int(next(line.split()[1] for line in status.splitlines() if line.startswith("VmHWM:"))) / 1024
    except (OSError, StopIteration, ValueError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _predict_child(side: int) -> dict:
    sys.path.insert(0, str(ROOT / "tests" / "eqhand"))
    import numpy as np
    import torch
    from PIL import Image

    import eqhand.checkpoint as ck
    from eqhand.apps.predict import predict_files
    from training_standins import TOPOLOGY_HASH, PlainNet, blueprint

    torch.manual_seed(0)
    tmp = Path(tempfile.mkdtemp(prefix="eqhand-bench-mem-"))
    ckpt = ck.save_checkpoint(tmp / "c.pt", model=PlainNet(4), model_config={"name": "standin_plain", "preset": "x",
                              "overrides": {"width": 4}}, topology_hash=TOPOLOGY_HASH, epoch=1,
                              train_config={"image_size": 64})
    rng = np.random.default_rng(0)
    tile = rng.integers(0, 256, (500, 500, 3), dtype=np.uint8)
    Image.fromarray(np.tile(tile, (side // 500 + 1, side // 500 + 1, 1))[:side, :side]).save(tmp / "photo.png",
                                                                                           compress_level=1)
    base = _peak_rss_mb()
    t0 = time.perf_counter()
    rec = predict_files(ckpt, [tmp / "photo.png"], tmp / "out", formats=["ply"], blueprint=blueprint(),
                        log=lambda s: None)
    seconds = time.perf_counter() - t0
    with Image.open(rec[0]["overlay"]) as ov:
        overlay_px = max(ov.size)
    return {"side": side, "peak_rss_mb": _peak_rss_mb(),
            "rss_before_mb": base, "seconds": seconds, "overlay_px": overlay_px,
            "overlay_bytes": os.path.getsize(rec[0]["overlay"])}


def _run_predict(side: int) -> dict:
    out = subprocess.run([sys.executable, __file__, "predict", str(side)], capture_output=True, text=True,
                         timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_predict_peak_memory_4000px(benchmark, bench_record):
    big, small = benchmark.pedantic(lambda: (_run_predict(4000), _run_predict(256)), rounds=1, iterations=1)
    extra = {"peak_rss_mb_4000px": round(big["peak_rss_mb"], 1), "peak_rss_mb_256px": round(small["peak_rss_mb"], 1),
             "extra_mb_for_4000px": round(big["peak_rss_mb"] - small["peak_rss_mb"], 1),
             "seconds_4000px": round(big["seconds"], 2), "seconds_256px": round(small["seconds"], 2),
             "overlay_px_4000px": big["overlay_px"], "overlay_kb_4000px": round(big["overlay_bytes"] / 1024)}
    benchmark.extra_info.update(extra)
    bench_record.add("memory", "predict_4000px", extra)
    print(f"\npredict peak RSS: 4000 px {big['peak_rss_mb']:.0f} MB ({big['seconds']:.1f} s), 256 px "
          f"{small['peak_rss_mb']:.0f} MB ({small['seconds']:.1f} s); overlay {big['overlay_px']} px, "
          f"{big['overlay_bytes'] / 1024:.0f} KiB")
    assert big["overlay_px"] <= 1024
    # a 4000 px RGB image is 48 MB decoded: allow a few copies of it, far from the 3 GB of before
    assert big["peak_rss_mb"] - small["peak_rss_mb"] < 600


def _synth_peak(n: int) -> tuple[float, float]:
    from eqhand.data import storage
    from eqhand.data.synthetic import SynthConfig

    def stub(task):  # what a real task returns, without rendering
        _, _, kind, i = task
        splits = ("train",) if kind == "train" else storage.VAL_SPLITS
        return [(s, {"stem": st, "index": i, "extra_rotation_deg": 0.0, "png_sha256": "0" * 64,
                     "npz_sha256": "1" * 64}) for s in splits for st in storage._stems(s, i)]

    real = storage._task
    storage._task = stub
    tmp = Path(tempfile.mkdtemp(prefix="eqhand-bench-synth-"))
    try:
        tracemalloc.start()
        t0 = time.perf_counter()
        storage.generate_dataset(tmp / "ds", n_train=n, n_val=max(1, n // 100), config=SynthConfig(size=16),
                                 workers=1, progress=False)
        seconds = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    finally:
        storage._task = real
        import shutil

        shutil.rmtree(tmp)
    return peak / 2**20, seconds


def test_synth_task_stream_memory_does_not_grow_with_n(benchmark, bench_record):
    (small, t_small), (big, t_big) = benchmark.pedantic(lambda: (_synth_peak(10**3), _synth_peak(10**5)),
                                                        rounds=1, iterations=1)
    extra = {"peak_traced_mb_1e3": round(small, 3), "peak_traced_mb_1e5": round(big, 3),
             "ratio": round(big / small, 3), "seconds_1e3": round(t_small, 2), "seconds_1e5": round(t_big, 2)}
    benchmark.extra_info.update(extra)
    bench_record.add("memory", "synth_task_stream", extra)
    print(f"\nsynth bookkeeping peak (tracemalloc): 10^3 hands {small:.2f} MB, 10^5 hands {big:.2f} MB "
          f"(ratio {big / small:.2f})")
    assert big < 2.0 * small + 1.0  # flat in n (100x more hands)
    # negative control: the same measurement sees the growth of a materialised task list (the old way)
    from eqhand.data.storage import task_stream

    def listed(n):
        tracemalloc.start()
        tasks = list(task_stream(Path("x"), {}, n, n // 100))
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        return peak, len(tasks)

    (l_small, _), (l_big, _) = listed(10**3), listed(10**5)
    bench_record.add("memory", "synth_task_list_negative_control", {"peak_traced_mb_1e3": round(l_small, 3),
                                                                   "peak_traced_mb_1e5": round(l_big, 3)})
    print(f"negative control, the task list materialised: 10^3 {l_small:.2f} MB, 10^5 {l_big:.2f} MB")
    assert l_big > 20 * l_small


if __name__ == "__main__":
    if sys.argv[1:2] == ["predict"]:
        print(json.dumps(_predict_child(int(sys.argv[2]))))
    else:
        pytest.main([__file__, "--benchmark-enable", "-p", "no:cacheprovider", "-s"])
