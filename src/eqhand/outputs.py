"""Output folders that a command may overwrite only where it wrote before.

The rule (issue 14): eqhand never deletes or replaces a file it did not write. A command that
writes into a folder keeps a record of the names it wrote there (``OUT/.eqhand-<tool>.json``);
``OutputFolder(out, tool).claim(names)`` refuses, before anything is written, a name that exists
in ``out`` and is not in that record, unless ``force`` (then the user asked for it by name).
Identity: after ``claim(names)`` and the writes, ``recorded(out, tool) >= set(names)``. Temporary
files a killed write of one of those names left (``.NAME.*.tmp``) are removed when the folder is opened.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

from eqcheck.util.atomic import atomic_write_text, temp_file
from eqhand.errors import OutputError, OutputExistsError

__all__ = ["OutputFolder", "recorded"]


def _record_path(out: Path, tool: str) -> Path:
    return out / f".eqhand-{tool}.json"


def recorded(out: str | os.PathLike, tool: str) -> set[str]:
    """The names ``tool`` recorded as written in ``out`` (empty when there is no readable record)."""
    try:
        data = json.loads(_record_path(Path(out), tool).read_text())
    except (OSError, ValueError):
        return set()
    names = data.get("written") if isinstance(data, dict) else None
    return {n for n in names if isinstance(n, str)} if isinstance(names, list) else set()


class OutputFolder:
    """A folder ``tool`` writes into (created if missing); see the module docstring."""

    def __init__(self, out: str | os.PathLike, tool: str, *, force: bool = False, option: str = "-o") -> None:
        self.path, self.tool, self.force, self.option = Path(out), tool, force, option
        if self.path.exists() and not self.path.is_dir():
            raise OutputError(f"{option} {self.path} is a file", expected="a folder for the outputs (new or existing)",
                              fix=f"choose another {option}")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            fd, probe = temp_file(prefix=".eqhand-write-test.", suffix=".tmp", dir=self.path)
            os.close(fd)
            os.unlink(probe)
        except OSError as exc:
            raise OutputError(f"{option} {self.path}: cannot write there ({exc.strerror or exc})",
                              expected="a folder this user can create files in",
                              fix=f"choose another {option} (or fix its permissions / attributes)") from None
        self.written = recorded(self.path, tool)
        mine = self.written | {_record_path(self.path, tool).name}
        for stale in self.path.glob(".*.tmp"):  # a killed earlier write of one of this tool's own files
            if stale.is_file() and any(stale.name.startswith(f".{n}.") for n in mine):
                stale.unlink(missing_ok=True)

    def claim(self, names: Iterable[str]) -> None:
        """Refuse (:class:`OutputExistsError`) if any of ``names`` exists but was not written by ``tool``."""
        names = list(names)
        foreign = [n for n in names if (self.path / n).exists() and n not in self.written]
        if foreign and not self.force:
            shown = ", ".join(foreign[:5]) + (" ..." if len(foreign) > 5 else "")
            raise OutputExistsError(
                f"{self.option} {self.path} already holds {len(foreign)} file(s) that eqhand {self.tool} did not "
                f"write and would replace ({shown})",
                fix=f"choose another {self.option}, move them, or pass --force to replace them")
        self.written |= set(names)
        atomic_write_text(_record_path(self.path, self.tool),
                          json.dumps({"tool": f"eqhand {self.tool}", "written": sorted(self.written)}, indent=1) + "\n")
