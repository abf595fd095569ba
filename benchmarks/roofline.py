"""The machine's roofline: a compute peak, a memory bandwidth, and each kernel's fraction of it.

For a kernel that does ``F`` floating-point operations and must move at least ``Q`` bytes between
memory and the core, the roofline time is ``t* = max(F / P, Q / B)`` with ``P`` the compute peak
(FLOP/s) and ``B`` the memory bandwidth (byte/s); the kernel's **roofline fraction** is
``t* / t`` for its measured time ``t`` (1 = at the roofline; it cannot exceed 1 when ``P`` and ``B``
are the machine's true peaks).

* ``P`` is the best of several measured kernels on the pinned threads: float32 matmul at a few
  shapes (MKL), a 3x3 convolution through oneDNN (channels-last) and a register-resident FMA loop
  compiled here with the system C compiler for the native vector width (``-march=native``): the
  FMA issue rate the core actually sustains (frequency x vector width x FMA pipes as executed).
  The nominal peak ``MHz x lanes x 2 (FMA) x 2 (pipes)`` from ``/proc/cpuinfo`` is recorded
  beside it, not used: the pipe count cannot be read from the CPU (AMD Zen 1 splits each 256-bit
  FMA into two 128-bit halves, so its nominal figure is twice what it can issue).
* ``B`` is a STREAM triad ``a = b + s c`` over float32 arrays at least 8x the last-level cache
  (3 x 4 bytes per element counted, STREAM's convention; write-allocate traffic not counted).

Every timing is the best process-CPU time of its rounds (one thread: the work done; the wall
clock adds the wait for a core on a shared machine).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["FMA_SOURCE", "best_cpu_s", "bf16_peak", "compute_peak", "cpu_flags", "fma_peak", "memory_bandwidth",
           "nominal_peak", "roofline", "last_level_cache_bytes"]

#: Twelve independent FMA chains of the native vector width, opaque to the optimiser (the asm
#: barrier keeps every chain): 12 x lanes x 2 FLOP per iteration.
FMA_SOURCE = r"""
#if defined(__AVX512F__)
#define W 64
#elif defined(__AVX__)
#define W 32
#else
#define W 16
#endif
typedef float vf __attribute__((vector_size(W)));
int lanes(void) { return W / 4; }
#define STEP(a) a = a * b + c
float fma_loop(long iters) {
    vf z = {0};
    vf a0 = z + 0.0f, a1 = z + 0.01f, a2 = z + 0.02f, a3 = z + 0.03f, a4 = z + 0.04f, a5 = z + 0.05f;
    vf a6 = z + 0.06f, a7 = z + 0.07f, a8 = z + 0.08f, a9 = z + 0.09f, a10 = z + 0.10f, a11 = z + 0.11f;
    vf b = z + 0.999999f, c = z + 1e-6f;
    for (long i = 0; i < iters; ++i) {
        STEP(a0); STEP(a1); STEP(a2); STEP(a3); STEP(a4); STEP(a5);
        STEP(a6); STEP(a7); STEP(a8); STEP(a9); STEP(a10); STEP(a11);
        __asm__ volatile("" : "+x"(a0), "+x"(a1), "+x"(a2), "+x"(a3), "+x"(a4), "+x"(a5),
                              "+x"(a6), "+x"(a7), "+x"(a8), "+x"(a9), "+x"(a10), "+x"(a11));
    }
    vf s = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + a8 + a9 + a10 + a11;
    float t = 0;
    for (int i = 0; i < W / 4; ++i) t += s[i];
    return t;
}
"""
FMA_CHAINS = 12


def best_cpu_s(fn: Callable[[], Any], rounds: int, warmup: int = 1) -> float:
    """Best process-CPU time of ``rounds`` calls after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    best = float("inf")
    for _ in range(rounds):
        c = time.process_time()
        fn()
        best = min(best, time.process_time() - c)
    return best


def cpu_flags() -> set[str]:
    """The ``flags`` of the first processor in ``/proc/cpuinfo`` (empty where there is none)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def _cpu_mhz() -> float | None:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz"):
                return float(line.split(":", 1)[1])
    except (OSError, ValueError):
        pass
    return None


def last_level_cache_bytes() -> int | None:
    """The largest cache of cpu0 (sysfs), in bytes."""
    sizes = []
    for p in Path("/sys/devices/system/cpu/cpu0/cache").glob("index*/size"):
        try:
            text = p.read_text().strip()
            mult = {"K": 1024, "M": 1024**2, "G": 1024**3}.get(text[-1], 1)
            sizes.append(int(text.rstrip("KMG")) * mult)
        except (OSError, ValueError):
            continue
    return max(sizes) if sizes else None


def nominal_peak(threads: int) -> dict[str, Any]:
    """``MHz x float32 lanes x 2 (FMA) x 2 (pipes assumed) x threads`` from ``/proc/cpuinfo`` (recorded only)."""
    flags, mhz = cpu_flags(), _cpu_mhz()
    lanes = 16 if "avx512f" in flags else 8 if "avx2" in flags or "avx" in flags else 4
    gflops = None if mhz is None else mhz * 1e-3 * lanes * 2 * 2 * threads
    return {"gflops": gflops, "mhz": mhz, "lanes": lanes, "fma_pipes_assumed": 2, "threads": threads}


def fma_peak(rounds: int = 15, iters: int = 2_000_000) -> dict[str, Any] | None:
    """The measured FMA issue rate of one thread (GFLOP/s), or None without a C compiler."""
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        return None
    with tempfile.TemporaryDirectory(prefix="eqhand-fma-") as tmp:
        src, lib = Path(tmp) / "fma.c", Path(tmp) / "fma.so"
        src.write_text(FMA_SOURCE)
        proc = subprocess.run([cc, "-O2", "-march=native", "-shared", "-fPIC", "-o", str(lib), str(src)],
                              capture_output=True, text=True, timeout=120)
        if proc.returncode != 0:
            return None
        so = ctypes.CDLL(str(lib))
        so.fma_loop.restype, so.fma_loop.argtypes = ctypes.c_float, [ctypes.c_long]
        lanes = int(so.lanes())
        best = best_cpu_s(lambda: so.fma_loop(iters), rounds=rounds)
    flops = iters * FMA_CHAINS * lanes * 2
    return {"kind": f"FMA loop, {lanes} float32 lanes, {FMA_CHAINS} chains (cc -O2 -march=native)",
            "flops": flops, "cpu_min_s": best, "gflops": flops / best / 1e9, "lanes": lanes, "threads": 1}


def _matmul(n: int, m: int, k: int, rounds: int) -> dict[str, Any]:
    import torch

    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(n, k, generator=g), torch.randn(k, m, generator=g)
    best = best_cpu_s(lambda: torch.mm(a, b), rounds=rounds, warmup=2)
    flops = 2 * n * m * k
    return {"kind": f"float32 matmul {n}x{k} @ {k}x{m}", "flops": flops, "cpu_min_s": best, "gflops": flops / best / 1e9}


def _conv(rounds: int) -> dict[str, Any]:
    import torch

    g = torch.Generator().manual_seed(0)
    n, c, hw, k = 8, 64, 56, 3
    x = torch.randn(n, c, hw, hw, generator=g).to(memory_format=torch.channels_last)
    conv = torch.nn.Conv2d(c, c, k, padding=1, bias=False).to(memory_format=torch.channels_last)
    with torch.no_grad():
        best = best_cpu_s(lambda: conv(x), rounds=rounds, warmup=2)
    flops = 2 * n * c * c * k * k * hw * hw
    return {"kind": f"float32 conv2d {c}->{c}, {k}x{k}, {hw}x{hw}, batch {n}, channels-last (oneDNN: "
                    f"{torch.backends.mkldnn.is_available()})", "flops": flops, "cpu_min_s": best,
            "gflops": flops / best / 1e9}


def compute_peak(threads: int) -> dict[str, Any]:
    """The compute peak: the best of the measured kernels (GFLOP/s), each kernel's figures beside it."""
    kernels: dict[str, Any] = {
        "matmul_512": _matmul(512, 512, 512, rounds=20),
        "matmul_1024": _matmul(1024, 1024, 1024, rounds=10),
        "matmul_2048": _matmul(2048, 2048, 2048, rounds=4),
        "matmul_4096x256x1024": _matmul(4096, 256, 1024, rounds=10),
        "conv2d_3x3": _conv(rounds=10),
    }
    fma = fma_peak() if threads == 1 else None  # the loop is one thread: a peak of one thread only
    if fma is not None:
        kernels["fma"] = fma
    best = max(kernels, key=lambda k: kernels[k]["gflops"])
    return {"gflops": kernels[best]["gflops"], "best_kernel": best, "kernels": kernels,
            "nominal": nominal_peak(threads), "threads": threads}


def bf16_peak(n: int = 1024, rounds: int = 5) -> dict[str, Any]:
    """bfloat16 matmul ``n^3`` (the kernel autocast's matmuls run): GFLOP/s, and whether the CPU has it natively.

    Where bf16 is emulated (no native flag) ``n`` is 512: the emulated kernel runs at about 1 GFLOP/s
    (measured on an AMD EPYC with AVX2: 0.5 GFLOP/s), so the 1024 cube would cost seconds per round.

    Recorded beside the float32 peak, not part of it; a bf16 training step's roofline uses the
    larger of the two (on a CPU without ``avx512_bf16`` / ``amx_bf16`` oneDNN emulates bf16 and this
    figure is below the float32 peak).
    """
    import torch

    flags = cpu_flags()
    native = bool({"avx512_bf16", "amx_bf16"} & flags)
    n = n if native else min(n, 512)
    g = torch.Generator().manual_seed(0)
    a = torch.randn(n, n, generator=g).bfloat16()
    b = torch.randn(n, n, generator=g).bfloat16()
    best = best_cpu_s(lambda: torch.mm(a, b), rounds=rounds, warmup=1)
    return {"kind": f"bfloat16 matmul {n}^3", "flops": 2 * n**3, "cpu_min_s": best, "gflops": 2 * n**3 / best / 1e9,
            "native": native}


def memory_bandwidth(rounds: int = 8) -> dict[str, Any]:
    """STREAM triad ``a = b + s c`` (float32) over arrays >= 8x the last-level cache (GB/s)."""
    import torch

    llc = last_level_cache_bytes() or 32 * 1024**2
    n = max(2**25, 8 * llc // 4)  # elements per array: >= 128 MiB and >= 8x the cache
    b, c = torch.rand(n), torch.rand(n)
    a = torch.empty(n)
    best = best_cpu_s(lambda: torch.add(b, c, alpha=3.0, out=a), rounds=rounds, warmup=1)
    moved = 3 * 4 * n
    read = best_cpu_s(lambda: b.sum(), rounds=rounds, warmup=1)
    return {"kind": "triad a = b + 3 c, float32", "elements": n, "array_bytes": 4 * n, "last_level_cache_bytes": llc,
            "bytes": moved, "cpu_min_s": best, "gbs": moved / best / 1e9, "read_gbs": 4 * n / read / 1e9}


def roofline(flops: float | None, min_bytes: float | None, seconds: float, peak_gflops: float | None,
             bandwidth_gbs: float | None) -> dict[str, Any]:
    """``{"roofline_s", "roofline_fraction", "bound"}`` of a kernel timed at ``seconds``.

    ``roofline_s = max(flops / peak, min_bytes / bandwidth)``; ``bound`` says which term is larger
    (``"compute"`` or ``"memory"``). A figure that is missing gives None.
    """
    terms = {}
    if flops and peak_gflops:
        terms["compute"] = flops / (peak_gflops * 1e9)
    if min_bytes and bandwidth_gbs:
        terms["memory"] = min_bytes / (bandwidth_gbs * 1e9)
    if not terms or seconds <= 0:
        return {"roofline_s": None, "roofline_fraction": None, "bound": None}
    bound = max(terms, key=lambda k: terms[k])
    return {"roofline_s": terms[bound], "roofline_fraction": terms[bound] / seconds, "bound": bound}
