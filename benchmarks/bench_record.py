"""One benchmark run, one record: ``reports/bench.json`` and ``reports/bench.md`` (docs/PERFORMANCE.md).

The benchmark tests fill named sections of a :class:`BenchRecord` (the ``bench_record`` fixture of
``benchmarks/conftest.py``) and state their targets with :meth:`BenchRecord.target`; at the end of
the session the record is written atomically as JSON (schema ``eqhand.bench/1``) and summarised in
Markdown. Every pytest-benchmark result of the session is also listed under ``benchmarks``, so a
benchmark file that does not use the fixture still lands in the record.

The record holds what was measured, never expected numbers: a section missing from a run is absent
from its file (``complete`` says whether every standard section was measured).
"""

from __future__ import annotations

import json
import math
import os
import platform
import tempfile
import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["SCHEMA", "SECTIONS", "BenchRecord", "Timing", "machine_info", "side_by_side", "to_markdown", "write_atomic"]

SCHEMA = "eqhand.bench/2"
#: The sections a full ``make bench`` run fills (docs/PERFORMANCE.md describes their keys).
SECTIONS = ("ceiling", "bandwidth", "emlp_vs_reference", "encoder_export", "training_steps")
#: CPU flags recorded in ``machine.flags`` (vector width, FMA, the low-precision dot products).
FLAGS_OF_INTEREST = ("sse4_2", "avx", "avx2", "fma", "f16c", "avx512f", "avx512bw", "avx512vl", "avx512_vnni",
                     "avx512_bf16", "avx512_fp16", "amx_tile", "amx_bf16", "amx_int8")


def machine_info() -> dict[str, Any]:
    """CPU model and flags, core count, torch version and thread setting, load average (shared machine)."""
    import torch

    cpu = platform.processor() or platform.machine()
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        lines = []
    cpu = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("model name")), cpu)
    have = next((set(ln.split(":", 1)[1].split()) for ln in lines if ln.startswith("flags")), set())
    flags = [f for f in FLAGS_OF_INTEREST if f in have]
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "torch_threads_default": torch.get_num_threads(),
        "cuda": torch.cuda.is_available(),
        "load_average": load,
        "flags": sorted(have),
        "flags_of_interest": flags,
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "bf16_native": bool({"avx512_bf16", "amx_bf16"} & set(flags)),
    }


@dataclass
class Timing:
    """Per-round wall-clock and process-CPU times of one side (seconds)."""

    wall: list[float]
    cpu: list[float]

    @property
    def min_s(self) -> float:
        return min(self.wall)

    @property
    def median_s(self) -> float:
        return statistics.median(self.wall)

    @property
    def cpu_min_s(self) -> float:
        return min(self.cpu)

    @property
    def cpu_median_s(self) -> float:
        return statistics.median(self.cpu)


def side_by_side(fns: Mapping[str, Callable[[], Any]], rounds: int, warmup: int) -> dict[str, Timing]:
    """Time every function ``rounds`` times after ``warmup`` untimed calls, interleaved round by round.

    The same rounds and warm-ups for every side, and interleaving (A, B, A, B, ...), so a change of
    the machine's load during the run hits all sides alike. Both the wall clock and the process CPU
    time are kept: on a machine shared with other processes the CPU time of a one-thread run is the
    work done, the wall time adds the waiting for a core.
    """
    if rounds < 1 or warmup < 0:
        raise ValueError(f"expected rounds >= 1 and warmup >= 0, got rounds={rounds}, warmup={warmup}")
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    out = {k: Timing([], []) for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            c, t = time.process_time(), time.perf_counter()
            fn()
            out[k].wall.append(time.perf_counter() - t)
            out[k].cpu.append(time.process_time() - c)
    return out


def _finite(x: Any) -> Any:
    """JSON without NaN / inf (written as null)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


class BenchRecord:
    """The results of one benchmark session, by section (see docs/PERFORMANCE.md for the keys)."""

    def __init__(self, threads: int | None = None) -> None:
        self.created = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        self.machine = machine_info()
        self.threads = threads
        self.sections: dict[str, dict[str, Any]] = {}
        self.targets: list[dict[str, Any]] = []
        self.benchmarks: list[dict[str, Any]] = []

    def add(self, section: str, key: str, entry: dict[str, Any]) -> dict[str, Any]:
        """Store ``entry`` as ``record[section][key]`` (a later add of the same key replaces it)."""
        if not isinstance(entry, dict):
            raise TypeError(f"expected a dict entry for {section}/{key}, got {type(entry).__name__}")
        self.sections.setdefault(section, {})[key] = entry
        return entry

    def roofline(self, flops: float | None, min_bytes: float | None, seconds: float, *,
                 bf16: bool = False) -> dict[str, Any]:
        """``flops``, ``min_bytes``, ``roofline_s``, ``roofline_fraction``, ``bound`` of a kernel timed at
        ``seconds`` against this session's ``ceiling`` and ``bandwidth`` (:func:`roofline.roofline`).

        ``bf16``: the peak is the larger of the float32 peak and the bf16 matmul rate.
        """
        from roofline import roofline

        ceiling, bw = self.sections.get("ceiling", {}), self.sections.get("bandwidth", {})
        peak = ceiling.get("gflops")
        if bf16 and peak is not None:
            peak = max(peak, (ceiling.get("bf16") or {}).get("gflops") or 0.0)
        return {"flops": flops, "min_bytes": min_bytes, **roofline(flops, min_bytes, seconds, peak, bw.get("gbs"))}

    def target(self, name: str, value: float, target: float, *, unit: str = "x", higher_is_better: bool = True) -> bool:
        """Record a goal (``value`` against ``target``) and return whether it was met."""
        met = bool(value >= target) if higher_is_better else bool(value <= target)
        self.targets = [t for t in self.targets if t["name"] != name]
        self.targets.append({"name": name, "value": float(value), "target": float(target), "unit": unit,
                             "higher_is_better": higher_is_better, "met": met})
        return met

    def to_json(self) -> dict[str, Any]:
        machine = dict(self.machine)
        try:
            machine["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
        except OSError:
            machine["load_average_end"] = None
        out: dict[str, Any] = {
            "schema": SCHEMA,
            "created": self.created,
            "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "complete": all(s in self.sections for s in SECTIONS),
            "machine": machine,
            "threads": self.threads,
        }
        for name in SECTIONS:
            if name in self.sections:
                out[name] = self.sections[name]
        for name, body in self.sections.items():
            out.setdefault(name, body)
        out["targets"] = self.targets
        out["benchmarks"] = self.benchmarks
        return _finite(out)


def write_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _ms(x: Any) -> str:
    return "-" if x is None else f"{1e3 * x:.2f}"


def _num(x: Any, fmt: str = ".1f") -> str:
    return "-" if x is None else format(x, fmt)


def _pct(x: Any) -> str:
    return "-" if x is None else f"{100 * x:.0f}%"


def to_markdown(rec: dict[str, Any]) -> str:
    """A short Markdown summary of a record (the tables of docs/PERFORMANCE.md)."""
    m = rec.get("machine", {})
    lines = [f"# Benchmarks ({rec.get('created')})", "",
             f"{m.get('cpu')}, {m.get('cores')} cores, torch {m.get('torch')}, {rec.get('threads')} thread(s) per "
             f"side; load average {m.get('load_average')} at the start, {m.get('load_average_end')} at the end "
             f"(a shared machine: timings are noisy, ratios are measured side by side).", ""]
    c, bw = rec.get("ceiling"), rec.get("bandwidth")
    if c:
        lines += [f"Compute peak: {c['gflops']:.1f} GFLOP/s ({c.get('best_kernel')}, best CPU-time round, "
                  f"{c.get('threads')} thread(s)); nominal {_num((c.get('nominal') or {}).get('gflops'))} GFLOP/s "
                  f"(MHz x lanes x 2 x 2 pipes assumed, not used); bf16 matmul "
                  f"{_num((c.get('bf16') or {}).get('gflops'))} GFLOP/s (native: {(c.get('bf16') or {}).get('native')}).", "",
                  "| peak kernel | GFLOP/s |", "|---|---|"]
        lines += [f"| {v['kind']} | {v['gflops']:.1f} |" for v in (c.get("kernels") or {}).values()]
        lines.append("")
    if bw:
        lines += [f"Memory bandwidth: {bw['gbs']:.1f} GB/s ({bw['kind']}, {bw['array_bytes'] / 2**20:.0f} MiB arrays; "
                  f"read-only sum {_num(bw.get('read_gbs'))} GB/s).", ""]
    e = rec.get("emlp_vs_reference")
    if e:
        lines += ["Times are the best round's process CPU time (wall clock in brackets); the same rounds and "
                  "warm-ups on both sides.", "",
                  "| EMLP layers vs emlp.nn.pytorch | eqhand (ms) | emlp.nn.pytorch (ms) | speed-up | speed-up, wall | "
                  "of roofline | bound | rounds |",
                  "|---|---|---|---|---|---|---|---|"]
        for k, v in e.items():
            lines.append(f"| {k} | {_ms(v.get('eqhand_cpu_min_s'))} ({_ms(v.get('eqhand_min_s'))}) | "
                         f"{_ms(v.get('emlp_cpu_min_s'))} ({_ms(v.get('emlp_min_s'))}) | {_num(v.get('speedup'), '.0f')}x | "
                         f"{_num(v.get('speedup_wall'), '.0f')}x | {_pct(v.get('roofline_fraction'))} | {v.get('bound')} | "
                         f"{v.get('rounds')} + {v.get('warmup_rounds')} |")
        lines.append("")
    x = rec.get("encoder_export")
    if x:
        lines += ["| encoder inference | live (ms) | exported (ms) | escnn's plain export (ms) | speed-up | "
                  "live of roofline | exported of roofline | max rel. error |",
                  "|---|---|---|---|---|---|---|---|"]
        for k, v in x.items():
            lines.append(f"| {k} | {_ms(v.get('live_cpu_min_s'))} | {_ms(v.get('exported_cpu_min_s'))} | "
                         f"{_ms(v.get('plain_export_cpu_min_s'))} | {_num(v.get('speedup'), '.2f')}x | "
                         f"{_pct(v.get('live_roofline_fraction'))} | {_pct(v.get('roofline_fraction'))} | "
                         f"{_num(v.get('max_rel_error'), '.1e')} |")
        lines.append("")
    t = rec.get("training_steps")
    if t:
        lines += ["| training step | batch | fp32 CPU min (ms) | bf16 CPU min (ms) | bf16 speed-up | GFLOP per step | "
                  "fp32 GFLOP/s | fp32 of roofline | bf16 of roofline |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for k, v in t.items():
            b = v.get("bf16") or {}
            lines.append(f"| {k} | {v.get('batch')} | {_ms(v.get('step_cpu_min_s'))} | {_ms(b.get('step_cpu_min_s'))} | "
                         f"{_num(b.get('speedup'), '.2f')}{'x' if b.get('speedup') else ''} | "
                         f"{_num((v.get('flops') or 0) / 1e9, '.3f')} | {_num(v.get('gflops'))} | "
                         f"{_pct(v.get('roofline_fraction'))} | {_pct(b.get('roofline_fraction'))} |")
        lines.append("")
    if rec.get("targets"):
        lines += ["| target | measured | goal | met |", "|---|---|---|---|"]
        for g in rec["targets"]:
            op = ">=" if g["higher_is_better"] else "<="
            lines.append(f"| {g['name']} | {g['value']:.3g} {g['unit']} | {op} {g['target']:g} {g['unit']} | "
                         f"{'yes' if g['met'] else 'NO'} |")
        lines.append("")
    return "\n".join(lines)
