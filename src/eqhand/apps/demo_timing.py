"""The demo's time per part: each training lane's wall time against the sum of its steps.

A lane is one worker process (:mod:`eqhand.apps.demo`) that trains and evaluates its models one
after the other. Its wall time is start-up (imports), then per model the trainer's parts
(:attr:`eqhand.train.TrainResult.timing`, kept by ``eqhand compare`` in ``RUN/timing.json``:
``set_up``, ``data``, ``step``, ``validate``, ``save``, ``plot``) and the final evaluation
(``RUN/eval.json``'s ``seconds``). The identity reported: ``lane wall = steps + everything else``;
``overhead = lane wall / steps - 1`` is the share of the lane spent outside optimiser steps (goal:
under 10 %).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["PARTS", "lane_breakdown", "format_breakdown"]

#: The trainer's parts, in the order they run.
PARTS = ("set_up", "data", "step", "validate", "save", "plot")


def lane_breakdown(lanes: Sequence[Sequence[str]], lane_wall_s: Mapping[str, float],
                   runs: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per lane: ``models``, ``wall_s``, per-part wall seconds summed over its models, ``eval_s``,
    ``steps_s``, ``other_s`` (start-up, and anything no part measured) and ``overhead``.

    ``runs`` is ``compare()["runs"]`` (keyed by model name, each with ``train_timing`` and
    ``eval_seconds``); a model trained before this demo (no timing) leaves its parts out.
    """
    rows = []
    for lane in lanes:
        key = "+".join(lane)
        parts = {p: 0.0 for p in PARTS}
        cpu = {p: 0.0 for p in PARTS}
        eval_s, timed = 0.0, True
        for name in lane:
            r = runs.get(name, {})
            t = (r.get("train_timing") or {}).get("parts")
            if not t:
                timed = False
                continue
            for p in PARTS:
                parts[p] += float((t.get(p) or {}).get("wall_s", 0.0))
                cpu[p] += float((t.get(p) or {}).get("cpu_s", 0.0))
            eval_s += float(r.get("eval_seconds") or 0.0)
        wall = lane_wall_s.get(key)
        steps = parts["step"]
        measured = sum(parts.values()) + eval_s
        rows.append({"lane": key, "models": list(lane), "wall_s": wall, "parts_wall_s": parts, "parts_cpu_s": cpu,
                     "eval_s": eval_s, "steps_s": steps, "timed": timed,
                     "other_s": None if wall is None else wall - measured,
                     "overhead": None if wall is None or steps <= 0 else wall / steps - 1.0})
    return rows


def format_breakdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows as a Markdown table (seconds, wall clock)."""
    head = ["lane", "wall", *PARTS, "final eval", "start-up + other", "outside steps"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        def f(x: Any) -> str:
            return "-" if x is None else f"{x:.1f}"
        cells = [r["lane"], f(r["wall_s"]), *(f(r["parts_wall_s"][p]) for p in PARTS), f(r["eval_s"]),
                 f(r["other_s"]), "-" if r["overhead"] is None else f"{100 * r['overhead']:.1f} %"]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)
