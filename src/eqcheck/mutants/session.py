"""The pytest side of mutation testing: one mutant (or a survey) per session, and its log.

The eqcheck plugin (:mod:`eqcheck.plugin`) calls these for ``--eqcheck-mutant=ID``,
``--eqcheck-mutant-survey=TARGET`` and ``--eqcheck-mutant-log=FILE``. The log is the contract
with the runner (:mod:`eqcheck.mutants.runner`), one JSON object written atomically at the end of
the session::

    {"mutant": "Encoder/fibre-pair-swap" | null, "stats": {"mutated": 12, "skipped: ...": 3},
     "failed": ["properties/test_encoder.py::test_x", ...], "passed": 17, "exitstatus": 1,
     "survey": {"Encoder": {"Encoder/fibre-pair-swap": {...description...}, ...}} | null,
     "modules": {"Encoder": ["Encoder: in image, out regular, group C8"]} | null}
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from eqcheck.mutants.hooks import Survey, install, parse_target

__all__ = ["MutationSession"]


class MutationSession:
    """What one pytest session does for mutation testing (nothing, when no option is given)."""

    def __init__(self, mutant: str | None, survey: list[str] | None, kinds: list[str] | None, log: str | None):
        if mutant and survey:
            raise ValueError("--eqcheck-mutant and --eqcheck-mutant-survey conflict: a survey runs the unmutated "
                             "suite to list the mutants; run one or the other")
        self.log = Path(log) if log else None
        self.mutant = install(mutant) if mutant else None
        self.survey = Survey([parse_target(t) for t in survey], kinds) if survey else None
        self.failed: list[str] = []
        self.passed = 0

    @property
    def active(self) -> bool:
        return self.mutant is not None or self.survey is not None or self.log is not None

    def outcome(self, nodeid: str, when: str, outcome: str) -> None:
        if outcome == "failed" and nodeid not in self.failed:
            self.failed.append(nodeid)
        elif outcome == "passed" and when == "call":
            self.passed += 1

    def finish(self, exitstatus: int) -> None:
        if self.log is None:
            return
        from eqcheck.mutants.record import write_json_atomic

        payload: dict[str, Any] = {
            "mutant": self.mutant.mutant.id if self.mutant else None,
            "stats": dict(self.mutant.stats) if self.mutant else {},
            "failed": self.failed,
            "passed": self.passed,
            "exitstatus": int(exitstatus),
            "survey": self.survey.found if self.survey else None,
            "modules": {k: sorted(v) for k, v in self.survey.modules.items()} if self.survey else None,
        }
        write_json_atomic(self.log, payload)

    def summary(self) -> str | None:
        if self.mutant is not None:
            stats = self.mutant.stats
            skipped = sum(n for k, n in stats.items() if k != "mutated")
            return (f"eqcheck mutant {self.mutant.mutant.id}: mutated {stats.get('mutated', 0)} calls"
                    + (f", skipped {skipped}" if skipped else ""))
        if self.survey is not None:
            n = sum(len(v) for v in self.survey.found.values())
            return f"eqcheck mutant survey: {n} applicable mutants at {', '.join(self.survey.found)}"
        return None

    def close(self) -> None:
        for h in (self.mutant, self.survey):
            if h is not None:
                h.remove()
