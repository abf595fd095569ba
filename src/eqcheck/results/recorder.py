"""The results recorder: every check made inside :func:`recording` is kept, then written as JSON.

:func:`eqcheck.check_equivariance`, :func:`eqcheck.trace_equivariance` and
:func:`eqcheck.lie_derivative` call :func:`record` with their result. Outside a :func:`recording`
block that does nothing; inside one the result goes to the active :class:`Collector`, labelled with
the block's ``test`` name. The pytest plugin opens one block per test (labelled with the test's
node id) around a session-wide collector, and writes ``<report dir>/results.json`` at the end
(schema ``eqcheck.results/1``, docs/RESULTS_SCHEMA.md). The active collector lives in a
:class:`contextvars.ContextVar`, so threads and asyncio tasks do not mix their records.

Outside pytest:

>>> with recording(test="my script") as c:
...     pass  # run checks here
>>> payload = c.payload(environment(seed=0))
>>> payload["schema"]
'eqcheck.results/1'

This module imports no torch: the plugin loads it in every pytest run.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import datetime
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from eqcheck.util.json_digest import with_digest
from eqcheck.util.atomic import atomic_write_text

__all__ = [
    "SCHEMA",
    "Collector",
    "recording",
    "record",
    "record_entry",
    "hypothesis_phase",
    "LABELS",
    "active",
    "environment",
    "write_results",
    "set_defaults",
    "get_default",
]

SCHEMA = "eqcheck.results/1"

#: Sections of the results JSON that hold lists of records.
SECTIONS = ("checks", "curves", "traces", "lie", "meshes")

_ACTIVE: contextvars.ContextVar[tuple["Collector", str | None, dict[str, str]] | None] = contextvars.ContextVar(
    "eqcheck_collector", default=None
)

#: The labels a :func:`recording` block may give the records that name none of their own.
LABELS = ("model", "stage")

# Session-wide defaults for checks that do not set them (the plugin's --eqcheck-seed/-dtype).
_DEFAULTS: dict[str, Any] = {"seed": 0, "dtype": None}


def set_defaults(**kwargs: Any) -> None:
    """Set defaults used by checks called with ``seed=None`` / ``dtype=None``.

    Keys: ``seed`` (int), ``dtype`` (``"float32"``, ``"float64"`` or None: the inputs' dtype).
    """
    for k, v in kwargs.items():
        if k not in _DEFAULTS:
            from eqcheck.errors import InvalidArgument

            raise InvalidArgument(f"unknown default {k!r}; known: {sorted(_DEFAULTS)}")
        _DEFAULTS[k] = v


def get_default(name: str) -> Any:
    """The current default ``seed`` or ``dtype`` (see :func:`set_defaults`)."""
    return _DEFAULTS[name]


class Collector:
    """Results gathered during a run: ``checks``, ``traces``, ``lie``, ``curves``, ``meshes`` (lists of
    JSON dicts) and ``training`` (a dict), in the layout of docs/RESULTS_SCHEMA.md."""

    def __init__(self) -> None:
        self.sections: dict[str, list[dict[str, Any]]] = {s: [] for s in SECTIONS}
        self.training: dict[str, Any] = {"tables": {}, "curves": {}}

    def __len__(self) -> int:
        return sum(len(v) for v in self.sections.values())

    @property
    def checks(self) -> list[dict[str, Any]]:
        return self.sections["checks"]

    def add(self, section: str, entry: dict[str, Any], test: str | None = None) -> None:
        """Append a JSON dict to ``section`` (one of :data:`SECTIONS`), labelled with ``test``."""
        if section not in SECTIONS:
            from eqcheck.errors import InvalidArgument

            raise InvalidArgument(f"section must be one of {SECTIONS}, got section={section!r}")
        entry = dict(entry)
        if test is not None and not entry.get("test"):
            entry["test"] = test
        self.sections[section].append(entry)

    def counts(self) -> dict[str, int]:
        """How many checks have each status."""
        out: dict[str, int] = {}
        for c in self.checks:
            out[c.get("status", "?")] = out.get(c.get("status", "?"), 0) + 1
        return out

    def payload(self, env: dict[str, Any]) -> dict[str, Any]:
        """The whole results document (``schema``, ``created``, ``environment`` and the sections)."""
        doc: dict[str, Any] = {
            "schema": SCHEMA,
            "created": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "environment": env,
        }
        for s in SECTIONS:
            doc[s] = list(self.sections[s])
        doc["training"] = self.training
        return doc


def active() -> Collector | None:
    """The collector :func:`record` writes to now, or None."""
    cur = _ACTIVE.get()
    return None if cur is None else cur[0]


@contextlib.contextmanager
def recording(test: str | None = None, into: Collector | None = None,
              labels: dict[str, str] | None = None) -> Iterator[Collector]:
    """Record every result made inside the block into ``into`` (a new :class:`Collector` if None),
    labelling each with ``test``; yields the collector.

    ``labels``: defaults for the keys of :data:`LABELS` (``model``, ``stage``), given to a record
    whose own value is empty; the record then lists them in ``labels_from_test`` (the pytest
    plugin takes them from the test's id and parameters)."""
    collector = Collector() if into is None else into
    unknown = set(labels or {}) - set(LABELS)
    if unknown:
        from eqcheck.errors import InvalidArgument

        raise InvalidArgument(f"labels may set {LABELS}, got {sorted(unknown)}")
    token = _ACTIVE.set((collector, test, {k: v for k, v in (labels or {}).items() if v}))
    try:
        yield collector
    finally:
        _ACTIVE.reset(token)


_SECTION_OF = {
    "CheckResult": "checks",
    "TraceResult": "traces",
    "LieResult": "lie",
}


def record(result: Any) -> None:
    """Record a :class:`~eqcheck.results.checks.CheckResult`, :class:`~eqcheck.results.checks.TraceResult` or
    :class:`~eqcheck.results.checks.LieResult` in the active collector (no-op outside :func:`recording`)."""
    cur = _ACTIVE.get()
    if cur is None:
        return
    collector, test, labels = cur
    section = _SECTION_OF.get(type(result).__name__)
    if section is None:
        from eqcheck.errors import InvalidArgument

        raise InvalidArgument(
            f"record() takes a CheckResult, TraceResult or LieResult, got {type(result).__name__}; "
            "use record_entry(section, dict) for curves and meshes"
        )
    if test is not None and getattr(result, "test", None) is None and dataclasses.is_dataclass(result):
        result.test = test
    collector.add(section, _annotated(result.to_json(), labels), test)


def record_entry(section: str, entry: dict[str, Any]) -> None:
    """Record a plain JSON dict (e.g. a curve ``{"name", "angles_deg", "rel_error", ...}`` or a mesh
    image) in ``section`` of the active collector (no-op outside :func:`recording`)."""
    cur = _ACTIVE.get()
    if cur is None:
        return
    collector, test, labels = cur
    json.dumps(entry)  # fail here, not at session end, when the entry is not JSON
    collector.add(section, _annotated(entry, labels), test)


def hypothesis_phase() -> str | None:
    """Inside a hypothesis test: ``"final"`` while hypothesis runs an explicit ``@example`` or
    replays the (shrunk) falsifying example it reports, ``"search"`` while it generates and
    shrinks; ``None`` outside one. Reads hypothesis only when the test imported it."""
    control = sys.modules.get("hypothesis.control")
    if control is None:
        return None
    try:
        context = control.current_build_context()
    except Exception:  # noqa: BLE001 - no build context: not inside a hypothesis test
        return None
    return "final" if getattr(context, "is_final", False) else "search"


def _annotated(entry: dict[str, Any], labels: dict[str, str]) -> dict[str, Any]:
    """``entry`` with the block's default labels where it has none, and the hypothesis phase."""
    entry = dict(entry)
    filled = [k for k, v in labels.items() if not entry.get(k)]
    for k in filled:
        entry[k] = labels[k]
    if filled:
        entry["labels_from_test"] = filled
    phase = hypothesis_phase()
    if phase is not None:
        entry["hypothesis"] = {"phase": phase}
    return entry


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _source_version() -> str | None:
    """eqcheck's own ``__version__``, when it runs from a source tree that pip did not install."""
    return getattr(sys.modules.get("eqcheck"), "__version__", None)


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git_commit(cwd: str | os.PathLike[str] | None) -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10
        )
        if out.returncode != 0:
            return None
        commit = out.stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=cwd, capture_output=True, text=True, timeout=10,
        )
        if dirty.returncode == 0 and dirty.stdout.strip():
            commit += "-dirty"
        return commit
    except (OSError, subprocess.SubprocessError):
        return None


def environment(seed: int | None = None, cwd: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """The ``environment`` block: versions, platform, CPU, GPU (if torch sees one), git commit, seed."""
    env: dict[str, Any] = {
        "python": platform.python_version(),
        "torch": _version("torch"),
        "escnn": _version("escnn"),
        "emlp": _version("emlp"),
        "numpy": _version("numpy"),
        "jax": _version("jax"),
        "hypothesis": _version("hypothesis"),
        "eqcheck": _version("eqcheck") or _source_version(),
        "eqhand": _version("eqhand"),
        "platform": platform.platform(),
        "machine": platform.node(),
        "cpu": _cpu(),
        "cpu_count": os.cpu_count(),
        "gpu": None,
        "git_commit": _git_commit(cwd),
        "seed": seed,
        "hypothesis_profile": os.environ.get("EQCHECK_PROFILE", "fast"),
    }
    torch = sys.modules.get("torch")
    if torch is not None:
        try:
            if torch.cuda.is_available():
                env["gpu"] = torch.cuda.get_device_name(0)
            env["torch_threads"] = torch.get_num_threads()
        except Exception:  # pragma: no cover - a broken CUDA setup must not lose the results
            pass
    return env


def write_results(path: str | os.PathLike[str], payload: dict[str, Any]) -> Path:
    """Write ``payload`` as JSON to ``path`` atomically (temp file in the same folder + os.replace), with
    its checksum (``"sha256"``, :func:`eqcheck.util.json_digest.with_digest`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # the file carries its own SHA-256 (eqcheck.util.json_digest): a reader refuses a damaged one
    return atomic_write_text(path, json.dumps(with_digest(payload), indent=1, allow_nan=False) + "\n")
