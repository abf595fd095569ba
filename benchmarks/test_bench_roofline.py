"""The machine's roofline (``make bench``): its compute peak and its memory bandwidth, recorded.

The ``roofline`` fixture (benchmarks/conftest.py) measures them once per session, the first time
a benchmark asks: the compute peak is the best of float32 matmul at four shapes, a oneDNN 3x3
convolution and a register-resident FMA loop (:mod:`roofline`); the bandwidth a STREAM triad over
arrays at least 8x the last-level cache. Every other benchmark's roofline fraction divides by them.
"""

from __future__ import annotations


def test_compute_peak_is_the_best_kernel(roofline):
    c = roofline.sections["ceiling"]
    kernels = c["kernels"]
    print(f"\ncompute peak: {c['gflops']:.1f} GFLOP/s ({c['best_kernel']}; {c['threads']} thread(s))")
    for k, v in kernels.items():
        print(f"  {k}: {v['gflops']:.1f} GFLOP/s ({v['kind']})")
    n = c["nominal"]
    print(f"  nominal (recorded, not used): {n['gflops']} GFLOP/s = {n['mhz']} MHz x {n['lanes']} lanes x 2 x "
          f"{n['fma_pipes_assumed']} pipes assumed")
    b = c["bf16"]
    print(f"  bf16 matmul: {b['gflops']:.1f} GFLOP/s (native bf16: {b['native']})")
    assert {"matmul_512", "matmul_1024", "matmul_2048", "conv2d_3x3"} <= set(kernels)
    assert c["gflops"] == max(v["gflops"] for v in kernels.values())  # the peak is one of them, exactly
    assert all(v["flops"] > 0 and v["cpu_min_s"] > 0 for v in kernels.values())


def test_memory_bandwidth_is_measured_far_beyond_the_caches(roofline):
    bw = roofline.sections["bandwidth"]
    print(f"\nmemory bandwidth: {bw['gbs']:.1f} GB/s triad ({bw['array_bytes'] / 2**20:.0f} MiB arrays, last-level "
          f"cache {bw['last_level_cache_bytes'] / 2**20:.0f} MiB); read-only sum {bw['read_gbs']:.1f} GB/s")
    assert bw["array_bytes"] >= 8 * bw["last_level_cache_bytes"]
    assert bw["gbs"] > 0 and bw["bytes"] == 3 * bw["array_bytes"]
