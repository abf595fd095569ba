"""A training run's log (``OUT/log.jsonl``, one JSON record per epoch) and its curves (``OUT/curves.png``).

``read_log(out) == records`` after ``write_log(out, records)``; both files are written atomically.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from eqcheck.util.atomic import atomic_open, atomic_write_text

__all__ = ["LOG_NAME", "PLOT_NAME", "read_log", "write_log", "plot_curves"]

LOG_NAME = "log.jsonl"
PLOT_NAME = "curves.png"


def read_log(out_dir: str | os.PathLike) -> list[dict[str, Any]]:
    """The per-epoch records of ``OUT/log.jsonl`` (empty when there is none)."""
    p = Path(out_dir) / LOG_NAME
    if not p.is_file():
        return []
    return [json.loads(line) for line in p.read_text().splitlines() if line.strip()]


def write_log(out_dir: Path, history: list[dict[str, Any]]) -> None:
    """Write the per-epoch records as ``OUT/log.jsonl``, atomically."""
    atomic_write_text(out_dir / LOG_NAME, "".join(json.dumps(r) + "\n" for r in history))


def plot_curves(history: list[dict[str, Any]], path: str | os.PathLike, title: str = "") -> Path:
    """Training curves (total / vertex / Laplacian loss, log scale; validation MPVPE) as a PNG."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    path = Path(path)
    fig = Figure(figsize=(9, 3.6), dpi=100)
    ax1, ax2 = fig.subplots(1, 2)
    ep = [r["epoch"] for r in history]
    for key, label in (("loss", "total"), ("vertex", "vertex $L_v$"), ("laplacian", "Laplacian $L_l$")):
        ys = [r[key] for r in history]
        if any(y > 0 for y in ys):
            ax1.plot(ep, ys, label=label)
    ax1.set_yscale("log")
    ax1.set_xlabel("epoch")
    ax1.set_ylabel("training loss (mm$^2$)")
    ax1.legend(fontsize=8)
    m = "mpvpe" if all("mpvpe" in r["val"] for r in history if r.get("val")) else "mpjpe"  # joints-only data
    val = [(r["epoch"], r["val"][m]) for r in history if r.get("val")]
    if val:
        ax2.plot([v[0] for v in val], [v[1] for v in val], marker="o", label=f"val {m.upper()}")
        pa = [(r["epoch"], r["val"][f"pa_{m}"]) for r in history if r.get("val")]
        ax2.plot([v[0] for v in pa], [v[1] for v in pa], marker=".", label=f"val PA-{m.upper()}")
        ax2.legend(fontsize=8)
    ax2.set_xlabel("epoch")
    ax2.set_ylabel("mesh error (mm)" if m == "mpvpe" else "joint error (mm)")
    if title:
        fig.suptitle(title)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.14, top=0.86, wspace=0.3)  # (tight_layout costs ~1 s)
    with atomic_open(path, "wb") as fh:  # its temporary is .NAME.*.tmp: clean_temporaries finds it
        fig.savefig(fh, format="png")
    return path
