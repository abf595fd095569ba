"""Shared set-up of the benchmark session (``make bench``): pinned threads and the one record.

* Every benchmark runs with ``EQHAND_BENCH_THREADS`` torch threads (default 1; ``0`` keeps torch's
  default), on both sides of every comparison. One thread by default: on the shared 2-core machine
  OpenMP's spin-waiting makes 2-thread timings meaningless when another process runs.
* The ``roofline`` fixture measures the machine's compute peak and memory bandwidth once per
  session, the first time a benchmark asks for it (:mod:`roofline`), into the record's ``ceiling``
  and ``bandwidth`` sections; :meth:`bench_record.BenchRecord.roofline` then gives any kernel's
  roofline fraction.
* The ``bench_record`` fixture is the session's :class:`bench_record.BenchRecord`; at the end of the
  session it is written to ``$EQHAND_BENCH_OUT/bench.json`` and ``bench.md`` (default ``reports/``),
  atomically, together with every pytest-benchmark result of the session. Nothing is written when
  the session measured nothing (e.g. ``--benchmark-disable``).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_record import BenchRecord, to_markdown, write_atomic  # noqa: E402

THREADS = int(os.environ.get("EQHAND_BENCH_THREADS", "1"))
_RECORD: BenchRecord | None = None


def _record() -> BenchRecord:
    global _RECORD
    if _RECORD is None:
        _RECORD = BenchRecord(threads=THREADS or None)
    return _RECORD


@pytest.fixture(scope="session", autouse=True)
def bench_threads():
    """Pin torch to ``THREADS`` threads for the whole session (0: torch's default); yields the count."""
    import torch

    before = torch.get_num_threads()
    _record()  # created first: it records torch's default thread count
    if THREADS > 0:
        torch.set_num_threads(THREADS)
    _record().threads = torch.get_num_threads()
    yield torch.get_num_threads()
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def bench_record() -> BenchRecord:
    """The session's benchmark record (docs/PERFORMANCE.md lists the sections and keys)."""
    return _record()


@pytest.fixture(scope="session")
def roofline(bench_record, bench_threads) -> BenchRecord:
    """The record with its ``ceiling`` (compute peak) and ``bandwidth`` sections measured (once)."""
    from roofline import bf16_peak, compute_peak, memory_bandwidth

    if "ceiling" not in bench_record.sections:
        peak = compute_peak(bench_threads)
        peak["bf16"] = bf16_peak()
        bench_record.sections["ceiling"] = peak
        bench_record.sections["bandwidth"] = memory_bandwidth()
    return bench_record


def _pytest_benchmark_rows(session) -> list[dict]:
    bs = getattr(session.config, "_benchmarksession", None)
    rows = []
    for b in getattr(bs, "benchmarks", None) or []:
        st = getattr(b, "stats", None)
        if st is None or not getattr(st, "data", None):
            continue
        rows.append({"name": b.fullname, "group": b.group, "min_s": st.min, "median_s": st.median,
                     "mean_s": st.mean, "rounds": st.rounds, "extra_info": dict(getattr(b, "extra_info", {}) or {})})
    return rows


def pytest_sessionfinish(session, exitstatus):
    rec = _RECORD
    if rec is None:
        return
    rec.benchmarks = _pytest_benchmark_rows(session)
    if not rec.sections and not rec.benchmarks:
        return
    out = Path(os.environ.get("EQHAND_BENCH_OUT", "reports"))
    data = rec.to_json()
    data["exit_status"] = int(exitstatus)
    write_atomic(out / "bench.json", json.dumps(data, indent=2, default=str) + "\n")
    write_atomic(out / "bench.md", to_markdown(data) + "\n")
    print(f"\nbenchmark record: {out / 'bench.json'} and {out / 'bench.md'}", file=sys.stderr)
