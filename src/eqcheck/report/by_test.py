"""The checks of a results file as a test run: one row per test, hypothesis's examples under it.

A *test unit* is the checks one test made of one model and stage against one group (key
``(test, model, stage, group)``; a check that names no test is a unit of its own). A test that
checks three models is three units, so that the summary's cells stay per model.

For a hypothesis test (its checks carry ``hypothesis.phase``, eqcheck.results.recorder), every
example hypothesis tried is one check. The unit shows one of them in full and folds the rest:

* the **counterexample**: the last check made while hypothesis replayed the (shrunk) example it
  reports (phase ``final``) that did not pass; the plugin gives it the example's text
  (``hypothesis.falsifying``);
* without one (the test passed), the worst example;

the examples tried while searching and shrinking (phase ``search``) and the explicit
``@example`` runs are folded, so that a broken model's test reads as one failure, not as 60
failed and 30 passed rows. A unit's status is its counterexample's, or else the worst status of
its checks; the pytest outcome is kept beside it (``test_outcome``).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from typing import Any

__all__ = ["SHOWN", "shown_status", "worst_status", "group_by_test", "fmt_angle", "sane_angles"]

#: What the page shows: a check whose status is the one it declared (``expected``), such as a
#: negative control that fails or an untestable module reported untested, counts as
#: ``as expected`` rather than as a failure; any other status is shown as it is.
SHOWN = ("passed", "as expected", "untested", "failed", "error")


def shown_status(check: dict) -> str:
    status, expected = check["status"], check.get("expected")
    return "as expected" if expected and expected == status and status != "passed" else status


def worst_status(statuses) -> str | None:
    """The worst of ``statuses`` in the order of :data:`SHOWN`, or None for none."""
    ranked = [s for s in SHOWN[::-1] if s in statuses]
    return ranked[0] if ranked else None


def _phase(check: dict) -> str | None:
    h = check.get("hypothesis")
    return h.get("phase") if isinstance(h, dict) else None


def _worst_rel(check: dict) -> float:
    w = check.get("worst") or {}
    x = w.get("rel_max") if isinstance(w, dict) else None
    if isinstance(x, str):  # "nan" / "inf": worse than any number
        return math.inf
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else -1.0


def _rank(check: dict) -> tuple[int, float]:
    return SHOWN.index(shown_status(check)), _worst_rel(check)


def group_by_test(checks: list[dict]) -> list[dict]:
    """The units of ``checks`` (dicts as in the results JSON, possibly with page keys added), in
    the order of their first check. Each: ``test``, ``title``, ``model``, ``stage``, ``group``,
    ``status`` (a :data:`SHOWN` value), ``outcome``, ``hypothesis`` (bool), ``checks`` (all),
    ``shown`` (checks shown in full), ``folded`` (the rest), ``counterexample`` (a check or
    None), ``falsifying`` (hypothesis's text for it, or None), ``phases`` (``{"final": n,
    "search": m}``), ``folded_counts`` (``[(status, n)]``), ``worst`` (the representative
    check's ``worst``)."""
    groups: dict[tuple, list[dict]] = {}
    for i, c in enumerate(checks):
        test = c.get("test") or None
        key = (test if test else f"#{i}", c.get("model") or "—", c.get("stage") or "—", c.get("group") or "—")
        groups.setdefault(key, []).append(c)
    units = []
    for (_, model, stage, group), members in groups.items():
        test = members[0].get("test") or None
        hyp = any(_phase(c) for c in members)
        counter = None
        if hyp:
            finals = [c for c in members if _phase(c) == "final" and c["status"] != "passed"]
            counter = finals[-1] if finals else None
            lead = counter if counter is not None else max(members, key=_rank)
            shown = [lead]
        else:
            lead = max(members, key=_rank)
            shown = list(members)
        folded = [c for c in members if not any(c is s for s in shown)]
        status = shown_status(counter) if counter is not None else worst_status({shown_status(c) for c in members})
        outcome = next((c.get("test_outcome") for c in members if c.get("test_outcome")), None)
        folded_counts = Counter(shown_status(c) for c in folded)
        units.append({
            "test": test, "title": test or members[0].get("name") or "(unnamed check)",
            "model": model, "stage": stage, "group": group, "status": status, "outcome": outcome,
            "hypothesis": hyp, "checks": members, "shown": shown, "folded": folded,
            "counterexample": counter,
            "falsifying": ((counter or {}).get("hypothesis") or {}).get("falsifying"),
            "phases": dict(Counter(_phase(c) for c in members if _phase(c))),
            "folded_counts": [(s, folded_counts[s]) for s in SHOWN if folded_counts[s]],
            "worst": lead.get("worst"),
            "labels_from_test": sorted({k for c in members for k in c.get("labels_from_test") or []}),
        })
    return units


def fmt_angle(degrees: float | None) -> str:
    """An angle for people: whole degrees as such (``90°``), others to two decimals
    (``126.11°``) or three significant digits below 1 degree (``0.0573°``), and anything under
    a millionth of a degree as ``<1e-6°`` (a rotation that no float32 input can tell from the
    identity; ``0°`` is kept for the identity itself)."""
    if degrees is None or not math.isfinite(degrees):
        return "—"
    d = abs(degrees)
    sign = "−" if degrees < 0 else ""
    if d == 0:
        return "0°"
    if d < 1e-6:
        return f"{sign}<1e-6°"
    if abs(d - round(d)) < 1e-9:
        return f"{sign}{int(round(d))}°"
    if d < 1:
        return f"{sign}{d:.3g}°"
    return f"{sign}{d:.2f}".rstrip("0").rstrip(".") + "°"


_DEGREES = re.compile(r"(-?\d+(?:\.\d+)?e[-+]?\d+)°")


def sane_angles(text: Any) -> Any:
    """``text`` (an element's label) with angles written in e-notation (``2.63e-154°``) as
    :func:`fmt_angle` writes them; other text and non-strings unchanged."""
    if not isinstance(text, str) or "e" not in text:
        return text
    return _DEGREES.sub(lambda m: fmt_angle(float(m.group(1))), text)
