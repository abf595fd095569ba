"""Run a test selection against every applicable mutant: one pytest subprocess per mutant and dtype.

1. **Baseline and survey.** For each dtype, the selection runs unmutated once, with
   ``--eqcheck-mutant-survey`` for every target: it must pass (otherwise a failure says nothing
   about a mutant, and the run stops, naming the failing tests), and the live modules it builds say
   which mutants apply (:func:`eqcheck.mutants.mutants_for`).
2. **Mutants.** Each ``(mutant, dtype)`` runs ``pytest -x --eqcheck-mutant=ID`` on the target's
   own tests first (``first``), then the rest of the selection. Killed when a test fails and the
   mutant ran; survived when everything passed; hypothesis does not shrink there (one failing
   example is a kill).
3. **Record.** After every run, ``reports/mutants.json`` is rewritten atomically
   (:mod:`eqcheck.mutants.record`); a second call resumes, reusing the runs whose mutant, dtype and
   selection match (``fresh=True`` starts over).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from eqcheck.mutants.hooks import mutant_from_id, parse_target
from eqcheck.mutants.kinds import KINDS
from eqcheck.mutants.record import format_score, load_record, save_record

__all__ = ["Plan", "parse_plan", "run_mutation", "run_one", "MutationRunError"]


class MutationRunError(RuntimeError):
    """The run cannot give a meaningful score (e.g. the unmutated selection fails)."""


@dataclass(frozen=True)
class Plan:
    """One target: ``target`` ("Class" or "Class:path"), ``label`` (the stage's name in the score),
    ``first`` (test paths run before the rest of the selection, usually the stage's own suite)."""

    target: str
    label: str
    first: tuple[str, ...] = field(default=())


def parse_plan(spec: str) -> Plan:
    """``"TARGET[=LABEL][@FIRST[,FIRST...]]"`` -> :class:`Plan`, e.g.
    ``"Encoder=encoder@properties/test_encoder.py"``."""
    head, _, first = spec.partition("@")
    target, _, label = head.partition("=")
    parse_target(target)  # raises ValueError with the format
    paths = tuple(p for p in first.split(",") if p)
    return Plan(target.strip(), (label or target).strip(), paths)


def _pytest(args: list[str], log: Path, timeout: float, env: dict[str, str], cwd: Path) -> tuple[int, dict, str, float]:
    """Run pytest in a subprocess; (exit status, log JSON or {}, output tail, seconds)."""
    import json

    cmd = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-q", "--eqcheck-no-report",
           f"--eqcheck-mutant-log={log}", *args]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
        code, out = proc.returncode, proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as e:
        code = -1
        out = f"timed out after {timeout:.0f} s\n" + ((e.stdout or b"").decode() if isinstance(e.stdout, bytes) else (e.stdout or ""))
    seconds = time.perf_counter() - t0
    try:
        data = json.loads(log.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        data = {}
    return code, data, out[-2000:], seconds


def _classify(code: int, log: dict) -> tuple[str, str]:
    mutated = int(log.get("stats", {}).get("mutated", 0))
    if code == -1:
        return "error", "timed out"
    if code == 0:
        return ("survived", "") if mutated else ("not reached", "the selection never called the mutated module")
    if code == 1:
        if mutated:
            return "killed", ""
        return "error", "tests failed although the mutant never ran (a failing or flaky selection?)"
    return "error", f"pytest exit status {code} (interrupted, usage error or nothing collected)"


def _expanded(selection: list[str], first: list[str], cwd: Path) -> list[str]:
    """``selection`` with each folder that holds one of ``first`` replaced by its test files
    (sorted), so that ``first`` really runs first: pytest merges a file given before its own
    folder into the folder's order."""
    out: list[str] = []
    for s in selection:
        folder = cwd / s
        if first and folder.is_dir() and any((cwd / f).resolve().is_relative_to(folder.resolve()) for f in first):
            files = sorted(p for p in folder.rglob("*.py") if p.name.startswith("test_") or p.name.endswith("_test.py"))
            out += [str(p.relative_to(cwd)) for p in files]
        else:
            out.append(s)
    return out


def run_one(mutant_id: str, selection: list[str], *, dtype: str = "float32", cwd: str | Path = ".",
            timeout: float = 600.0, stop_first: bool = True) -> dict[str, Any]:
    """Run ``selection`` once with ``mutant_id`` installed (no baseline, no record): ``{"id",
    "dtype", "status", "killed_by", "mutated_calls", "seconds", "detail"}``."""
    mutant_from_id(mutant_id)
    with tempfile.TemporaryDirectory(prefix="eqcheck-mutant-") as tmp:
        args = (["-x"] if stop_first else []) + [f"--eqcheck-mutant={mutant_id}", f"--eqcheck-dtype={dtype}", *selection]
        code, log, tail, seconds = _pytest(args, Path(tmp) / "log.json", timeout, _env(1), Path(cwd))
    status, detail = _classify(code, log)
    return {"id": mutant_id, "dtype": dtype, "status": status, "killed_by": log.get("failed", []),
            "mutated_calls": int(log.get("stats", {}).get("mutated", 0)), "seconds": round(seconds, 2),
            "detail": detail or None, "output_tail": tail if status == "error" else None}


def _env(jobs: int) -> dict[str, str]:
    env = dict(os.environ)
    if jobs > 1:  # share the cores between the subprocesses instead of oversubscribing them
        threads = str(max(1, (os.cpu_count() or 1) // jobs))
        for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            env.setdefault(var, threads)
    return env


def run_mutation(
    plans: list[Plan],
    selection: list[str],
    *,
    dtypes: tuple[str, ...] = ("float32",),
    kinds: list[str] | None = None,
    out: str | Path = "reports/mutants.json",
    fresh: bool = False,
    jobs: int = 1,
    timeout: float = 600.0,
    cwd: str | Path = ".",
    progress: bool = True,
    echo: Any = print,
) -> dict[str, Any]:
    """Baseline + survey, then every applicable ``(mutant, dtype)``; returns the record (also
    written to ``out``). Raises :class:`MutationRunError` when a baseline fails."""
    if not plans:
        raise ValueError("no --target given: name the module(s) to mutate, e.g. --target Encoder")
    if not selection:
        raise ValueError("no test selection given: put the pytest arguments after --, e.g. -- properties/")
    for d in dtypes:
        if d not in ("float32", "float64"):
            raise ValueError(f"dtype must be float32 or float64, got {d!r}")
    cwd, out = Path(cwd), Path(out)
    t_start = time.perf_counter()
    record = {"schema": "eqcheck.mutants/1", "baselines": {}, "runs": []} if fresh else load_record(out)
    try:
        from eqcheck.results.recorder import environment

        record["environment"] = environment(cwd=cwd)
    except Exception as e:  # noqa: BLE001 - the score does not depend on the environment block
        record["environment"] = {"python": sys.version.split()[0], "problem": f"{type(e).__name__}: {e}"}
    env = _env(jobs)
    survey_args = [f"--eqcheck-mutant-survey={p.target}" for p in plans]
    if kinds:
        survey_args.append(f"--eqcheck-mutant-kinds={','.join(kinds)}")
    survey_key = {"selection": list(selection), "targets": [p.target for p in plans], "kinds": kinds}
    tmp = Path(tempfile.mkdtemp(prefix="eqcheck-mutants-"))

    # 1. baselines (one per dtype, reused when the selection, targets and kinds are the same)
    todo = [d for d in dtypes if not (
        record["baselines"].get(d, {}).get("key") == survey_key and record["baselines"][d].get("exitstatus") == 0)]
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {pool.submit(_pytest, [f"--eqcheck-dtype={d}", *survey_args, *selection], tmp / f"base-{d}.json",
                               timeout, env, cwd): d for d in todo}
        for fut in as_completed(futures):
            d = futures[fut]
            code, log, tail, seconds = fut.result()
            record["baselines"][d] = {"key": survey_key, "exitstatus": code, "seconds": round(seconds, 2),
                                      "failed": log.get("failed", []), "survey": log.get("survey") or {},
                                      "modules": log.get("modules") or {}}
            echo(f"eqcheck mutate: baseline {d}: exit {code} in {seconds:.0f} s")
            if code != 0:
                save_record(out, record)
                raise MutationRunError(
                    f"the unmutated selection {' '.join(selection)} fails in {d} (pytest exit {code}; failed: "
                    f"{', '.join(log.get('failed', [])) or 'see below'}): a mutant's failure would mean nothing. "
                    f"Fix the suite first.\n{tail}")
    save_record(out, record)

    # 2. the mutants the live modules admit
    applicable: dict[str, dict[str, Any]] = {}
    by_target = {p.target: p for p in plans}
    for d in dtypes:
        for target, found in record["baselines"][d]["survey"].items():
            for mid, desc in found.items():
                applicable.setdefault(mid, {**desc, "label": by_target[target].label})
    for p in plans:
        if not any(m["target"] == p.target for m in applicable.values()):
            echo(f"eqcheck mutate: no mutant applies to {p.target} in this selection (modules seen: "
                 f"{record['baselines'][dtypes[0]]['modules'].get(p.target) or 'none'})")
    order = {p.target: i for i, p in enumerate(plans)}
    kind_order = {k.name: i for i, k in enumerate(KINDS)}
    ids = sorted(applicable, key=lambda m: (order[applicable[m]["target"]], kind_order.get(applicable[m]["kind"], 99)))

    def selection_of(mid: str) -> list[str]:
        first = list(by_target[applicable[mid]["target"]].first)
        return first + [s for s in _expanded(selection, first, cwd) if s not in first]

    done = {(r["id"], r["dtype"], tuple(r.get("selection", []))): r for r in record["runs"]}
    jobs_todo = [(m, d) for d in dtypes for m in ids if (m, d, tuple(selection_of(m))) not in done]
    reused = len(ids) * len(dtypes) - len(jobs_todo)
    if reused:
        echo(f"eqcheck mutate: resuming, {reused} run(s) reused from {out}")
    runs = [done[(m, d, tuple(selection_of(m)))] for d in dtypes for m in ids if (m, d, tuple(selection_of(m))) in done]

    bar = None
    if progress and jobs_todo:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs_todo), desc="mutants", unit="run", file=sys.stderr, dynamic_ncols=True)
    counts = {"killed": 0, "survived": 0}
    t_all = time.perf_counter()
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {}
        for i, (mid, d) in enumerate(jobs_todo):
            mutant_from_id(mid)  # a malformed survey entry fails here, loudly
            args = ["-x", f"--eqcheck-mutant={mid}", f"--eqcheck-dtype={d}", *selection_of(mid)]
            futures[pool.submit(_pytest, args, tmp / f"run-{i}.json", timeout, env, cwd)] = (mid, d)
        for fut in as_completed(futures):
            mid, d = futures[fut]
            code, log, tail, seconds = fut.result()
            status, detail = _classify(code, log)
            entry = {**applicable[mid], "dtype": d, "selection": selection_of(mid), "status": status,
                     "killed_by": log.get("failed", []) if status == "killed" else [],
                     "mutated_calls": int(log.get("stats", {}).get("mutated", 0)), "seconds": round(seconds, 2),
                     "detail": detail or None}
            if status == "error":
                entry["output_tail"] = tail
            runs.append(entry)
            record["runs"] = runs + [r for r in record["runs"] if r not in runs]
            save_record(out, record)
            if status in counts:
                counts[status] += 1
            if bar is not None:
                bar.set_postfix(killed=counts["killed"], survived=counts["survived"], refresh=False)
                bar.update(1)
    if bar is not None:
        bar.close()
    record["runs"] = sorted(runs, key=lambda r: (dtypes.index(r["dtype"]) if r["dtype"] in dtypes else 9,
                                                 ids.index(r["id"]) if r["id"] in ids else 999))
    record["last_run"] = {"seconds": round(time.perf_counter() - t_start, 2),
                          "mutant_seconds": round(time.perf_counter() - t_all, 2), "jobs": jobs, "dtypes": list(dtypes),
                          "targets": [p.target for p in plans], "labels": [p.label for p in plans]}
    save_record(out, record)
    echo(format_score([r for r in record["runs"] if r["id"] in applicable and r["dtype"] in dtypes]))
    return record
