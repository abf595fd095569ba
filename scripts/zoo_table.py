"""Run the peers' zoos and write their tables into docs/WHICH_ACTIONS.md.

    PYTHONPATH=src python scripts/zoo_table.py [--only e3nn|escnn] [--rounds 5] [--json out.json]

The zoos are tests/eqcheck/interop/zoo_e3nn.py (e3nn's modules with irreps, float32 and float64,
each beside e3nn's ``assert_equivariant``) and zoo_escnn.py (escnn's 2D and 3D module kinds beside
escnn's own ``check_equivariance``); each module has a parity-only and a rotation-only broken twin
(see their docstrings). Every row comes from this run: the verdicts of eqcheck's zero-declaration
``check_equivariance(m)`` and of the peer's own check, and the median time of both on the same
input and the same group elements (interleaved rounds, one process, ``torch.set_num_threads(1)``).
The tables replace the text between ``<!-- zoo-table:e3nn -->`` / ``<!-- /zoo-table:e3nn -->``
(and the same for escnn); the raw rows go to ``--json`` when given.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "WHICH_ACTIONS.md"
sys.path.insert(0, str(ROOT / "tests" / "eqcheck" / "interop"))

RIGHT = {"correct": "passed", "parity twin": "failed", "rotation twin": "failed"}
MARK = {"passed": "pass", "failed": "fail", "error": "error", "untested": "untested"}


def _cell(rows: dict, kinds: tuple[str, ...], key: str) -> str:
    out = []
    for k in kinds:
        r = rows.get(k)
        if r is None:
            out.append("n/a")
            continue
        v = r[key]
        out.append(MARK.get(v, v) + ("" if v == RIGHT[k] else " (wrong)" if v in ("passed", "failed") else ""))
    return " / ".join(out)


def _ms(v: float | None) -> str:
    return "" if v is None else f"{v * 1e3:.0f}"


def _e3nn_rows(rounds: int) -> list[dict]:
    import torch
    import zoo_e3nn as z

    rows = []
    for e in z.entries():
        for dt in (torch.float32, torch.float64):
            for kind in z.KINDS:
                t0 = time.perf_counter()
                rows.append(z.compare(e, dt, kind, rounds=rounds, timed=kind == "correct"))
                print(f"  {e.name} {dt} {kind}: {rows[-1]['eqcheck']} / e3nn {rows[-1]['e3nn']} "
                      f"({time.perf_counter() - t0:.1f} s)", flush=True)
    return rows


def _escnn_rows(rounds: int) -> list[dict]:
    import zoo_escnn as z

    rows = []
    for e in z.entries():
        for kind in z.KINDS:
            if kind == "parity twin" and not e.reflections:
                continue
            t0 = time.perf_counter()
            rows.append(z.compare(e, kind, rounds=rounds, timed=kind == "correct"))
            print(f"  {e.name} {e.space} {kind}: {rows[-1]['eqcheck']} / escnn {rows[-1]['escnn']} "
                  f"({time.perf_counter() - t0:.1f} s)", flush=True)
    return rows


def _group(rows: list[dict], key: tuple[str, ...]) -> dict:
    out: dict = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in key), {})[r["kind"]] = r
    return out


def e3nn_table(rows: list[dict]) -> str:
    kinds = ("correct", "parity twin", "rotation twin")
    lines = ["| e3nn module | dtype | eqcheck, no declaration: correct / parity twin / rotation twin | "
             "e3nn `assert_equivariant` | eqcheck ms | e3nn ms | ratio | note |",
             "|---|---|---|---|---|---|---|---|"]
    for (name, dtype), by in _group(rows, ("module", "dtype")).items():
        c = by["correct"]
        note = "; ".join(x for x in (c["note"], "e3nn needs irreps_in= / irreps_out= passed" if c["e3nn_needs_irreps"]
                                     else "") if x)
        lines.append(f"| {name} | {dtype} | {_cell(by, kinds, 'eqcheck')} | {_cell(by, kinds, 'e3nn')} | "
                     f"{_ms(c.get('eqcheck_s'))} | {_ms(c.get('e3nn_s'))} | {c['eqcheck_s'] / c['e3nn_s']:.2f} | {note} |")
    return "\n".join(lines)


def escnn_table(rows: list[dict]) -> str:
    kinds = ("correct", "parity twin", "rotation twin")
    lines = ["| escnn module | group | eqcheck, no declaration: correct / parity twin / rotation twin | "
             "escnn `check_equivariance()` | elements | eqcheck ms | escnn's method ms | ratio | note |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (name, space), by in _group(rows, ("module", "space")).items():
        c = by["correct"]
        why = c["escnn_reason"] if c["escnn"] == "error" else ""
        note = "; ".join(x for x in (c["note"], why) if x)
        lines.append(f"| {name} | {space} | {_cell(by, kinds, 'eqcheck')} | {_cell(by, kinds, 'escnn')} | "
                     f"{c['eqcheck_elements']} | {_ms(c.get('eqcheck_s'))} | {_ms(c.get('escnn_s'))} | "
                     f"{c['eqcheck_s'] / c['escnn_s']:.2f} | {note} |")
    return "\n".join(lines)


def replace_block(text: str, tag: str, body: str) -> str:
    pattern = re.compile(rf"(<!-- zoo-table:{tag} -->\n).*?(\n<!-- /zoo-table:{tag} -->)", re.S)
    if not pattern.search(text):
        raise SystemExit(f"{DOC}: no <!-- zoo-table:{tag} --> ... <!-- /zoo-table:{tag} --> block to fill")
    return pattern.sub(lambda m: m.group(1) + body + m.group(2), text)


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", choices=("e3nn", "escnn"))
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    warnings.filterwarnings("ignore")
    import torch

    torch.set_num_threads(1)
    from eqcheck.util.atomic import atomic_write_text

    machine = f"{_cpu()}, {os.cpu_count()} cores, torch {torch.__version__}, one thread"
    text = DOC.read_text()
    out: dict = {"machine": machine}
    for tag, rows_of, table in (("e3nn", _e3nn_rows, e3nn_table), ("escnn", _escnn_rows, escnn_table)):
        if args.only not in (None, tag):
            continue
        print(f"{tag} zoo:", flush=True)
        rows = out[tag] = rows_of(args.rounds)
        wrong = [r for r in rows if r["eqcheck"] != RIGHT[r["kind"]]]
        peer_wrong = [r for r in rows if r[tag] != RIGHT[r["kind"]]]
        ratios = sorted(r["eqcheck_s"] / r[f"{tag}_s"] for r in rows if r.get("eqcheck_s"))
        run = (f"Run {time.strftime('%Y-%m-%d')}, {machine}, {args.rounds} timed rounds: {len(rows)} checks, "
               f"{len(wrong)} eqcheck verdicts wrong, {len(peer_wrong)} of {tag}'s not right (errors included); "
               f"time ratio eqcheck / {tag} {ratios[0]:.2f} to {ratios[-1]:.2f} (median {ratios[len(ratios) // 2]:.2f}).")
        text = replace_block(text, tag, table(rows) + "\n\n" + run)
        print(f"{tag}: {len(rows)} checks, {len(wrong)} eqcheck verdicts wrong", flush=True)
    atomic_write_text(DOC, text)
    if args.json:
        atomic_write_text(args.json, json.dumps(out, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
