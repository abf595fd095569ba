"""The mutation record (``reports/mutants.json``, schema ``eqcheck.mutants/1``) and its score.

One JSON object, rewritten atomically after every mutant run, so an interrupted run resumes where
it stopped (a run is reused when its mutant, dtype and test selection are the same)::

    {"schema": "eqcheck.mutants/1", "updated": "2026-12-15T02:40:00Z", "environment": {...},
     "baselines": {"float32": {"exitstatus": 0, "seconds": 61.2, "selection": [...]}},
     "runs": [{"id": "Encoder/fibre-pair-swap", "target": "Encoder", "label": "encoder",
               "kind": "fibre-pair-swap", "side": "output", "what": "...", "breaks": "...",
               "dtype": "float32", "selection": ["properties/test_encoder.py", "properties"],
               "status": "killed" | "survived" | "not reached" | "error",
               "killed_by": ["properties/test_encoder.py::test_..."], "mutated_calls": 12,
               "seconds": 9.1, "detail": "..."}]}

Status: *killed* (a test failed with the mutant installed and the mutant ran), *survived* (it ran
and every test passed), *not reached* (the selection never called the mutated module), *error*
(pytest could not run, timed out, or tests failed without the mutant running). The score of a
stage is ``killed / (killed + survived + error)``; *not reached* mutants are listed, not scored.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from eqcheck.util.atomic import atomic_write_text

__all__ = ["SCHEMA", "STATUSES", "load_record", "save_record", "write_json_atomic", "score_table", "format_score"]

SCHEMA = "eqcheck.mutants/1"
STATUSES = ("killed", "survived", "not reached", "error")


def load_record(path: str | Path) -> dict[str, Any]:
    """The record at ``path``; an empty one when the file is missing. ``ValueError`` saying how to
    fix it when the file is not a mutation record."""
    path = Path(path)
    if not path.exists():
        return {"schema": SCHEMA, "baselines": {}, "runs": []}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path} is not readable JSON ({type(e).__name__}: {e}); delete it or pass --fresh") from None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA or not isinstance(data.get("runs"), list):
        found = data.get("schema") if isinstance(data, dict) else type(data).__name__
        raise ValueError(f"{path} is not an {SCHEMA} record (found schema {found!r}); delete it or pass --fresh")
    data.setdefault("baselines", {})
    return data


def write_json_atomic(path: str | Path, payload: Any) -> Path:
    """``payload`` as JSON at ``path``: a temporary file in the same folder, then ``os.replace``
    (a reader never sees half a file; an interrupted write leaves the old one)."""
    return atomic_write_text(path, json.dumps(payload, indent=1, allow_nan=False) + "\n")


def save_record(path: str | Path, record: dict[str, Any]) -> Path:
    """Write ``record`` atomically (:func:`write_json_atomic`), stamped with the time."""
    record["updated"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    return write_json_atomic(path, record)


def score_table(runs: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (label, dtype), in first-seen order: counts per status, ``score`` (None when
    nothing was scored) and the ``survivors`` (ids)."""
    rows: dict[tuple[str, str], dict[str, Any]] = {}
    for r in runs:
        key = (r.get("label") or r.get("target") or "?", r.get("dtype") or "?")
        row = rows.setdefault(key, {"label": key[0], "dtype": key[1], **{s: 0 for s in STATUSES},
                                    "survivors": [], "errors": [], "not_reached": []})
        status = r.get("status")
        if status in STATUSES:
            row[status] += 1
        if status == "survived":
            row["survivors"].append(r.get("id"))
        elif status == "error":
            row["errors"].append(r.get("id"))
        elif status == "not reached":
            row["not_reached"].append(r.get("id"))
    for row in rows.values():
        scored = row["killed"] + row["survived"] + row["error"]
        row["scored"] = scored
        row["score"] = row["killed"] / scored if scored else None
    return list(rows.values())


def format_score(runs: list[dict[str, Any]]) -> str:
    """The score per stage and dtype, and every survivor with what it breaks: for the terminal."""
    lines = ["mutation score (killed / applicable):"]
    for row in score_table(runs):
        pct = "—" if row["score"] is None else f"{100 * row['score']:.0f}%"
        extra = []
        if row["error"]:
            extra.append(f"{row['error']} error")
        if row["not reached"]:
            extra.append(f"{row['not reached']} not reached")
        lines.append(f"  {row['label']:<14} {row['dtype']:<8} {row['killed']:>3} / {row['scored']:<3} {pct:>5}"
                     + (f"  ({', '.join(extra)})" if extra else ""))
    survivors = [r for r in runs if r.get("status") in ("survived", "error")]
    if survivors:
        lines.append("survivors (no test failed) and errors:")
        for r in survivors:
            lines.append(f"  {r['status']:<8} {r['id']} [{r.get('dtype')}]: {r.get('breaks', '')}")
            if r.get("detail"):
                lines.append(f"           {r['detail']}")
    else:
        lines.append("no survivors")
    return "\n".join(lines)
