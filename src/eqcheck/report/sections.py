"""Report sections read from files beside the results: the mutation score and the performance run,
and the stage-level view of a per-layer trace.

* ``mutants.json`` (``eqcheck.mutants/1``, written by ``eqcheck mutate`` / ``make mutants``): the
  mutation score per stage and dtype, each mutant's status, what it breaks and which test killed it.
* ``bench.json`` (``eqhand.bench/1``, written by ``make bench``; docs/PERFORMANCE.md): the machine,
  the matmul ceiling, the stated targets and every benchmark's timings.

Both are optional: a missing file is shown as absent, an unreadable one says why; the page renders
either way. Every value is passed to the template as data (autoescaped there).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from eqcheck.errors import EqcheckError
from eqcheck.report.schema import is_finite, read_json

__all__ = ["read_optional", "mutation_context", "bench_context", "stage_levels"]


def read_optional(path: str | Path, schema: str) -> tuple[dict | None, str | None]:
    """``(data, problem)``: the JSON object at ``path`` if it has ``"schema": schema``; ``(None,
    None)`` when the file is missing; ``(None, why)`` when it cannot be used."""
    path = Path(path)
    if not path.is_file():
        return None, None
    try:
        data = read_json(path, f"an {schema} record", "rerun the command that writes it")
    except EqcheckError as e:
        return None, f"{path.name} is not readable JSON: {e}"
    if not isinstance(data, dict) or data.get("schema") != schema:
        found = data.get("schema") if isinstance(data, dict) else type(data).__name__
        return None, f"{path.name} is not an {schema} record (found schema {found!r})"
    return data, None


def mutation_context(record: dict | None) -> dict | None:
    """Rows per (stage, dtype) with the score, and the runs grouped by stage, for the template."""
    if not record:
        return None
    from eqcheck.mutants.record import score_table

    runs = [r for r in record.get("runs") or [] if isinstance(r, dict)]
    rows = score_table(runs)
    stages: dict[str, list[dict]] = {}
    for r in runs:
        stages.setdefault(str(r.get("label") or r.get("target") or "?"), []).append({
            "id": str(r.get("id", "?")), "kind": str(r.get("kind", "")), "dtype": str(r.get("dtype", "")),
            "status": str(r.get("status", "")), "breaks": str(r.get("breaks", "")),
            "killed_by": [str(t) for t in r.get("killed_by") or []][:3],
            "seconds": r.get("seconds") if is_finite(r.get("seconds")) else None,
            "detail": str(r.get("detail") or ""),
        })
    total_killed = sum(row["killed"] for row in rows)
    total_scored = sum(row["scored"] for row in rows)
    last = record.get("last_run") if isinstance(record.get("last_run"), dict) else {}
    return {"rows": rows, "stages": list(stages.items()), "killed": total_killed, "scored": total_scored,
            "score": total_killed / total_scored if total_scored else None, "updated": record.get("updated"),
            "seconds": last.get("seconds") if is_finite(last.get("seconds")) else None,
            "jobs": last.get("jobs"), "baselines": {str(k): v.get("seconds") for k, v in
                                                   (record.get("baselines") or {}).items() if isinstance(v, dict)}}


def _num(x: Any) -> Any:
    return x if is_finite(x) else None


def bench_context(bench: dict | None) -> dict | None:
    """The machine, the ceiling, the targets and the benchmark rows of ``bench.json``."""
    if not bench:
        return None
    machine = bench.get("machine") if isinstance(bench.get("machine"), dict) else {}
    ceiling = bench.get("ceiling") if isinstance(bench.get("ceiling"), dict) else {}
    targets = [t for t in bench.get("targets") or [] if isinstance(t, dict)]
    rows = [b for b in bench.get("benchmarks") or [] if isinstance(b, dict)]
    return {
        "created": bench.get("created"), "complete": bench.get("complete"), "threads": bench.get("threads"),
        "exit_status": bench.get("exit_status"),
        "machine": [(str(k), v if isinstance(v, (str, int, float, bool)) or v is None else json.dumps(v))
                    for k, v in machine.items()],
        "ceiling": {"gflops": _num(ceiling.get("gflops")), "n": ceiling.get("n"), "kind": ceiling.get("kind")}
        if ceiling else None,
        "targets": [{"name": str(t.get("name", "")), "value": _num(t.get("value")), "target": _num(t.get("target")),
                     "unit": str(t.get("unit") or ""), "met": t.get("met")} for t in targets],
        "benchmarks": [{"name": str(b.get("name", "")), "group": str(b.get("group") or ""),
                        "min_s": _num(b.get("min_s")), "median_s": _num(b.get("median_s")),
                        "rounds": b.get("rounds")} for b in rows],
    }


def _short_name(name: str, prefix: str) -> str:
    return name[len(prefix):] if prefix and name.startswith(prefix) else name


def stage_levels(trace: dict) -> dict:
    """The trace's top-level modules (no traced ancestor; e.g. the five stages of a model) and,
    under each, its traced submodules. ``(model)`` (the whole model) stays at the top level.

    Returns ``{"stages": [layer + {"short", "children", "failure_inside"}], "nested": bool,
    "prefix": the common prefix dropped from short names}``.
    """
    layers = trace.get("layers") or []
    names = [str(layer["module"]) for layer in layers]
    present = set(names)

    def top_of(name: str) -> str:
        parts = name.split(".")
        for i in range(1, len(parts)):
            anc = ".".join(parts[:i])
            if anc in present:
                return anc
        return name

    tops = [n for n in names if top_of(n) == n]
    dotted = [n for n in tops if "." in n]
    prefix = ""
    if dotted and len(dotted) == len([n for n in tops if n != "(model)"]):
        heads = {n.rsplit(".", 1)[0] for n in dotted}
        if len(heads) == 1:
            prefix = heads.pop() + "."
    children: dict[str, list[dict]] = {n: [] for n in tops}
    for layer, n in zip(layers, names):
        t = top_of(n)
        if t != n:
            children[t].append({**layer, "short": _short_name(n, t + ".")})
    first = trace.get("first_failure")
    by_name = {n: layer for layer, n in zip(layers, names)}
    # stages in forward order: by the first finished call inside each (children finish first)
    first_seen = {}
    for i, n in enumerate(names):
        first_seen.setdefault(top_of(n), i)
    ordered = sorted(tops, key=lambda n: (n == "(model)", first_seen[n]))
    stages = [{**by_name[n], "short": _short_name(n, prefix), "children": children[n],
               "failure_inside": first if first and first != n and top_of(first) == n else None}
              for n in ordered]
    return {"stages": stages, "nested": any(children.values()), "prefix": prefix}
