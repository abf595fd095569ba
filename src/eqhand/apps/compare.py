"""``eqhand compare``: the paper's Tables 1-3 for EMLP, MLP and GNN, trained with one preset.

For each model, the run directory ``RUNS/<preset>/<model>/`` is trained (or resumed) with
:func:`eqhand.train.train` unless its ``latest.pt`` has finished the preset's epochs; the final
model is then evaluated on every validation split available (``val``, ``val_rot90/180/270``,
``val_rot45``; :mod:`eqhand.evaluate`). The tables, each beside the paper's numbers:

* **Table 1**: training vertex loss ``L_v`` and Laplacian loss ``L_l`` (Eq. 1, Eq. 2) of the last
  epoch, in mm^2 (the paper does not state its unit; its values near 1e-6 suggest metres or a
  normalised scale, so m^2 = mm^2 * 1e-6 is given too).
* **Table 2**: mesh error (MPVPE, mm) on the fixed-orientation set and on the rotated set (the mean
  over 90, 180 and 270 degrees, the paper's protocol), plus rotated / fixed, the 45-degree set,
  PA-MPVPE and F@5/15 mm.
* **Table 3**: trainable parameters per component (encoder / reshaper / decoder / total), in
  millions. For the EMLP, "reshaper" is the vector map plus the 3D projection.

Written atomically to ``OUT/tables-<preset>.md``, ``OUT/table{1,2,3}-<preset>.csv`` and
``OUT/tables-<preset>.json``. Evaluation results are cached per checkpoint in the run directory
(``eval.json``), so a rerun only does what is missing. ``OUT`` and each run directory are held
(:mod:`eqhand.folder_lock`) while they are used: a second writer of either is refused.
"""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import torch

from eqhand import checkpoint as ckpt_io
from eqhand import inference
from eqcheck.util.atomic import atomic_write_text
from eqhand.blueprint import Blueprint, resolve
from eqhand.errors import UsageError
from eqhand.run_log import read_log
from eqhand.folder_lock import hold_folder
from eqhand.evaluate import SPLITS, evaluate_splits, summarise, write_json
from eqhand.presets import TrainConfig, get_preset
from eqhand.registry import MODEL_NAMES

__all__ = [
    "MODELS",
    "LABELS",
    "PAPER",
    "count_parameters",
    "compare",
    "build_tables",
    "write_tables",
    "render_markdown",
    "training_curves",
]

MODELS = MODEL_NAMES
LABELS = {"emlp": "EMLP", "mlp": "MLP", "gnn": "GNN"}

#: The paper's numbers (quoted, real-world data of Ge et al. 2019; not measurements of this project).
PAPER: dict[str, dict[str, dict[str, float]]] = {
    "table1": {"MLP": {"vertex_loss": 1e-6, "laplacian_loss": 1e-6},
               "GNN": {"vertex_loss": 1e-5, "laplacian_loss": 4e-5},
               "EMLP": {"vertex_loss": 5e-6, "laplacian_loss": 3e-6}},
    "table2": {"MLP": {"fixed_mm": 5.33, "rotated_mm": 143.10},
               "GNN": {"fixed_mm": 6.02, "rotated_mm": 138.5},
               "EMLP": {"fixed_mm": 9.67, "rotated_mm": 10.41}},
    "table3": {"MLP": {"encoder": 235.73, "reshaper": 11.73, "decoder": 45.80, "total": 293.26},
               "GNN": {"encoder": 235.73, "reshaper": 11.73, "decoder": 0.56, "total": 348.02},
               "EMLP": {"encoder": 0.06, "reshaper": 1.11, "decoder": 0.52, "total": 1.69}},
}
PAPER_NOTES = ("The paper's GNN total (348.02 M) is not the sum of its parts (248.02 M); it is quoted as printed. "
               "The paper's numbers are on the real-world dataset of Ge et al. (500 train / 83 val); this run's on "
               "the data named at the top.")


# ---------------------------------------------------------------------------------------------
# parameters (Table 3)

_COMPONENTS = {
    "encoder": ("encoder",),
    "reshaper": ("reshaper", "vector_map", "projection"),
    "decoder": ("decoder",),
}


def count_parameters(model: torch.nn.Module) -> dict[str, int]:
    """Trainable parameters per component: ``encoder``, ``reshaper``, ``decoder``, ``other``, ``total``.

    Components are the model's submodules reachable as attributes of those names (``model.encoder``
    and so on, also when they are held in a ``ModuleList`` and exposed as properties; the EMLP's
    ``vector_map`` and ``projection`` count as its reshaper); shared parameters are counted once.
    Stored tensor sizes (``numel``), which is what the paper's Table 3 reports for its PyTorch models.
    """
    seen: set[int] = set()
    out = {k: 0 for k in (*_COMPONENTS, "other")}
    for comp, names in _COMPONENTS.items():
        for n in names:
            sub = getattr(model, n, None)
            if isinstance(sub, torch.nn.Module):
                for p in sub.parameters():
                    if p.requires_grad and id(p) not in seen:
                        seen.add(id(p))
                        out[comp] += p.numel()
    for p in model.parameters():
        if p.requires_grad and id(p) not in seen:
            seen.add(id(p))
            out["other"] += p.numel()
    out["total"] = sum(out[k] for k in (*_COMPONENTS, "other"))
    return out


# ---------------------------------------------------------------------------------------------
# one model

#: Settings that may differ between a stored run and the comparison's config (a longer schedule
#: continues the run; how often it was validated does not change the model).
_MAY_DIFFER = {"epochs", "max_steps", "val_every", "val_batch_size", "num_workers"}


def _changed_settings(saved: Mapping[str, Any], cfg: TrainConfig) -> list[str]:
    now = cfg.to_dict()
    return [f"{k}: run {saved.get(k)!r}, now {v!r}" for k, v in now.items()
            if k not in _MAY_DIFFER and k in saved and saved[k] != v]

#: Where compare keeps the last training call's time per part (:attr:`eqhand.train.TrainResult.timing`).
TIMING_NAME = "timing.json"


def _read_timing(run_dir: Path) -> dict[str, Any] | None:
    path = run_dir / TIMING_NAME
    try:
        return json.loads(path.read_text()) if path.is_file() else None
    except json.JSONDecodeError:
        return None


def _eval_seconds(cache: Path) -> float | None:
    try:
        return json.loads(cache.read_text()).get("seconds") if cache.is_file() else None
    except json.JSONDecodeError:
        return None


def _run_model(name: str, cfg: TrainConfig, *, data: Path, run_dir: Path, splits: Iterable[str], train_missing: bool,
               progress: bool, blueprint: Blueprint, eval_limit: int | None) -> dict[str, Any]:
    from eqhand.train import train

    latest = run_dir / ckpt_io.LATEST
    done = False
    if latest.is_file():
        ck = ckpt_io.load_checkpoint(latest)
        changed = _changed_settings(ck["train_config"], cfg)
        if changed:
            raise UsageError(
                f"{run_dir} holds a {name} run with other settings ({'; '.join(changed)}); its numbers would not "
                f"belong to this comparison. Delete {run_dir} or pass another runs directory (--runs).")
        done = ck["epoch"] >= cfg.epochs or (cfg.max_steps is not None and ck["global_step"] >= cfg.max_steps)
    t0 = time.perf_counter()
    trained_now = False
    if not done:
        if not train_missing:
            raise FileNotFoundError(f"{run_dir} holds no finished {cfg.preset} run of {name}; run without --no-train "
                                    f"(or `eqhand train --model {name} --preset {cfg.preset} --out {run_dir}`)")
        res = train(cfg, out_dir=run_dir, data=data, resume=True, blueprint=blueprint, progress=progress)
        trained_now = True
        write_json({"precision": res.precision, "parts": res.timing, "wall_s": time.perf_counter() - t0},
                   run_dir / TIMING_NAME)
    train_time = time.perf_counter() - t0
    ck = ckpt_io.load_checkpoint(latest)
    model, ck = inference.model_from_checkpoint(ck, blueprint=blueprint)
    history = read_log(run_dir)
    key = {"epoch": ck["epoch"], "global_step": ck["global_step"], "splits": list(splits), "limit": eval_limit,
           "data": str(Path(data).resolve())}
    cache = run_dir / "eval.json"
    evals = None
    if cache.is_file():
        cached = json.loads(cache.read_text())
        if cached.get("key") == key:
            evals = cached["results"]
    if evals is None:
        if progress:
            print(f"[{name}] evaluating on {', '.join(splits)}", flush=True)
        t1 = time.perf_counter()
        evals = evaluate_splits(model, data, splits=splits, image_size=ck["train_config"]["image_size"],
                                neighbours=blueprint.mesh.neighbours, limit=eval_limit)
        write_json({"key": key, "results": evals, "seconds": time.perf_counter() - t1}, cache)
    last = history[-1] if history else ck["metrics"]
    return {
        "model": name, "label": LABELS.get(name, name), "run_dir": str(run_dir), "epochs": ck["epoch"],
        "global_step": ck["global_step"], "train_config": ck["train_config"], "model_config": ck["model_config"],
        "final_train": {k: last.get(k) for k in ("loss", "vertex", "laplacian")},
        "train_seconds_total": float(sum(r.get("time_s", 0.0) for r in history)),
        "train_timing": _read_timing(run_dir), "eval_seconds": _eval_seconds(cache),
        "trained_now": trained_now, "wall_seconds_this_call": train_time,
        "parameters": count_parameters(model), "evaluation": evals, "summary": summarise(evals),
        "history": history,
    }


# ---------------------------------------------------------------------------------------------
# tables

def build_tables(runs: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, dict[str, Any]]]:
    """``{"table1": {label: {...}}, "table2": ..., "table3": ...}`` from the per-model records."""
    t1, t2, t3 = {}, {}, {}
    for r in runs.values():
        lab = r["label"]
        ft = r["final_train"]
        t1[lab] = {"vertex_loss": ft["vertex"], "laplacian_loss": ft["laplacian"],
                   "vertex_loss_m2": None if ft["vertex"] is None else ft["vertex"] * 1e-6,
                   "laplacian_loss_m2": None if ft["laplacian"] is None else ft["laplacian"] * 1e-6,
                   "epochs": r["epochs"]}
        s, ev = r["summary"], r["evaluation"]
        row = {"fixed_mm": s["fixed"], "rotated_mm": s["rotated"], "ratio": s["ratio"], "rot45_mm": s["rot45"]}
        for split, key in (("val", "fixed"), ("val_rot90", "rot90"), ("val_rot180", "rot180"),
                           ("val_rot270", "rot270"), ("val_rot45", "rot45")):
            if split in ev:
                row[f"{key}_pa_mm"] = ev[split]["pa_mpvpe"]
                row[f"{key}_f5"] = ev[split]["f@5mm"]
                row[f"{key}_f15"] = ev[split]["f@15mm"]
                for m, col in (("mpjpe", "mpjpe_mm"), ("pa_mpjpe", "pa_mpjpe_mm"), ("auc_20_50", "auc"),
                               ("orientation_deg", "orient_deg")):
                    if m in ev[split]:  # joints regressed from the mesh (eqhand.hand.joints)
                        row[f"{key}_{col}"] = ev[split][m]
        rot = [(ev[sp]["mpjpe"], ev[sp]["count"]) for sp in ("val_rot90", "val_rot180", "val_rot270")
               if sp in ev and "mpjpe" in ev[sp]]
        if rot:
            row["rotated_mpjpe_mm"] = sum(v * n for v, n in rot) / sum(n for _, n in rot)
        t2[lab] = row
        p = r["parameters"]
        t3[lab] = {k: p[k] / 1e6 for k in ("encoder", "reshaper", "decoder", "total")}
        if p.get("other"):
            t3[lab]["other"] = p["other"] / 1e6
    return {"table1": t1, "table2": t2, "table3": t3}


def _fmt(v: Any, kind: str = "g") -> str:
    if v is None:
        return "—"
    if isinstance(v, str):
        return v
    if kind == "mm":
        return f"{v:.2f}"
    if kind == "M":
        return f"{v:.2f}" if v >= 0.01 else f"{v:.4f}"
    if kind == "ratio":
        return f"{v:.2f}"
    if kind == "f":
        return f"{v:.3f}"
    return f"{v:.3g}"


def render_markdown(tables: Mapping[str, Any], meta: Mapping[str, Any]) -> str:
    """The three tables in the paper's layout, this run's numbers beside the paper's."""
    order = [m for m in ("MLP", "GNN", "EMLP") if m in tables["table1"]] + \
            [m for m in tables["table1"] if m not in ("MLP", "GNN", "EMLP")]
    L = [f"# Tables 1-3, `{meta['preset']}` preset", "",
         f"Data: `{meta['data']}`. Machine: {meta['machine']}. Generated {meta['created']}.", "",
         "## Table 1: training loss (last epoch)", "",
         "| Method | vertex loss L_v (mm²) | Laplacian loss L_l (mm²) | L_v (m²) | L_l (m²) | paper L_v | paper L_l |",
         "|---|---|---|---|---|---|---|"]
    for m in order:
        r, p = tables["table1"][m], PAPER["table1"].get(m, {})
        L.append(f"| {m} | {_fmt(r['vertex_loss'])} | {_fmt(r['laplacian_loss'])} | {_fmt(r['vertex_loss_m2'])} | "
                 f"{_fmt(r['laplacian_loss_m2'])} | {_fmt(p.get('vertex_loss'))} | {_fmt(p.get('laplacian_loss'))} |")
    L += ["", "## Table 2: mesh error (MPVPE, mm)", "",
          "| Method | fixed orientation | rotated orientation (90/180/270) | rotated / fixed | all 45° multiples | "
          "paper fixed | paper rotated | paper ratio |", "|---|---|---|---|---|---|---|---|"]
    for m in order:
        r, p = tables["table2"][m], PAPER["table2"].get(m, {})
        pr = p["rotated_mm"] / p["fixed_mm"] if p else None
        L.append(f"| {m} | {_fmt(r['fixed_mm'], 'mm')} | {_fmt(r['rotated_mm'], 'mm')} | {_fmt(r['ratio'], 'ratio')} | "
                 f"{_fmt(r['rot45_mm'], 'mm')} | {_fmt(p.get('fixed_mm'), 'mm')} | {_fmt(p.get('rotated_mm'), 'mm')} | "
                 f"{_fmt(pr, 'ratio')} |")
    L += ["", "After Procrustes alignment (FreiHAND protocol): PA-MPVPE (mm) and F-scores, fixed / rotated 90°:", "",
          "| Method | PA-MPVPE fixed | PA-MPVPE rot90 | F@5mm fixed | F@15mm fixed | F@5mm rot90 | F@15mm rot90 |",
          "|---|---|---|---|---|---|---|"]
    for m in order:
        r = tables["table2"][m]
        L.append(f"| {m} | {_fmt(r.get('fixed_pa_mm'), 'mm')} | {_fmt(r.get('rot90_pa_mm'), 'mm')} | "
                 f"{_fmt(r.get('fixed_f5'), 'f')} | {_fmt(r.get('fixed_f15'), 'f')} | {_fmt(r.get('rot90_f5'), 'f')} | "
                 f"{_fmt(r.get('rot90_f15'), 'f')} |")
    if any("fixed_mpjpe_mm" in tables["table2"][m] for m in order):
        L += ["", "Joints (21, regressed from the mesh; root-relative at the wrist): MPJPE and PA-MPJPE (mm), "
              "3D PCK AUC over 20-50 mm, in-plane orientation error of wrist -> middle knuckle (degrees):", "",
              "| Method | MPJPE fixed | MPJPE rotated | PA-MPJPE fixed | PA-MPJPE rot90 | AUC fixed | AUC rot90 | "
              "orientation fixed | orientation rot90 |", "|---|---|---|---|---|---|---|---|---|"]
        for m in order:
            r = tables["table2"][m]
            L.append(f"| {m} | {_fmt(r.get('fixed_mpjpe_mm'), 'mm')} | {_fmt(r.get('rotated_mpjpe_mm'), 'mm')} | "
                     f"{_fmt(r.get('fixed_pa_mpjpe_mm'), 'mm')} | {_fmt(r.get('rot90_pa_mpjpe_mm'), 'mm')} | "
                     f"{_fmt(r.get('fixed_auc'), 'f')} | {_fmt(r.get('rot90_auc'), 'f')} | "
                     f"{_fmt(r.get('fixed_orient_deg'), 'mm')} | {_fmt(r.get('rot90_orient_deg'), 'mm')} |")
    L += ["", "## Table 3: trainable parameters (millions)", "",
          "| Method | encoder | reshaper | decoder | total | paper encoder | paper reshaper | paper decoder | paper total |",
          "|---|---|---|---|---|---|---|---|---|"]
    for m in order:
        r, p = tables["table3"][m], PAPER["table3"].get(m, {})
        L.append(f"| {m} | {_fmt(r['encoder'], 'M')} | {_fmt(r['reshaper'], 'M')} | {_fmt(r['decoder'], 'M')} | "
                 f"{_fmt(r['total'], 'M')} | {_fmt(p.get('encoder'), 'M')} | {_fmt(p.get('reshaper'), 'M')} | "
                 f"{_fmt(p.get('decoder'), 'M')} | {_fmt(p.get('total'), 'M')} |")
    L += ["", f"Notes: {PAPER_NOTES} Table 1 is the mean over the last training epoch; the paper does not state "
          "the unit of its losses. Table 2 uses each model's final checkpoint. Table 3 counts stored parameters "
          "of the preset's model sizes.", ""]
    for line in meta.get("notes", []):
        L.append(f"- {line}")
    return "\n".join(L) + "\n"


def _csv(table: Mapping[str, Mapping[str, Any]], paper: Mapping[str, Mapping[str, Any]]) -> str:
    cols = list(dict.fromkeys(k for row in table.values() for k in row))
    pcols = list(dict.fromkeys(k for row in paper.values() for k in row))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["method", *cols, *[f"paper_{c}" for c in pcols]])
    for m, row in table.items():
        w.writerow([m, *["" if row.get(c) is None else row.get(c) for c in cols],
                    *["" if paper.get(m, {}).get(c) is None else paper[m][c] for c in pcols]])
    return buf.getvalue()


def _atomic_text(path: Path, text: str) -> Path:
    return atomic_write_text(path, text)


def write_tables(tables: Mapping[str, Any], meta: Mapping[str, Any], out_dir: str | os.PathLike,
                 runs: Mapping[str, Any] | None = None) -> dict[str, Path]:
    """Write the Markdown, the three CSVs and the JSON; returns their paths."""
    out = Path(out_dir)
    p = meta["preset"]
    paths = {"markdown": _atomic_text(out / f"tables-{p}.md", render_markdown(tables, meta))}
    for t in ("table1", "table2", "table3"):
        paths[t] = _atomic_text(out / f"{t}-{p}.csv", _csv(tables[t], PAPER[t]))
    slim = {m: {k: v for k, v in r.items() if k != "history"} for m, r in (runs or {}).items()}
    paths["json"] = write_json({"meta": dict(meta), "tables": tables, "paper": PAPER, "paper_notes": PAPER_NOTES,
                                "runs": slim}, out / f"tables-{p}.json")
    return paths


def training_curves(runs: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, list]]:
    """Series for the HTML report (equal length per entry): ``MODEL`` with the per-epoch training
    losses, and ``MODEL (validation)`` with the validation MPVPE at the epochs it was measured."""
    curves = {}
    for r in runs.values():
        h = r["history"]
        curves[r["label"]] = {
            "epoch": [x["epoch"] for x in h],
            "train_loss": [x["loss"] for x in h],
            "vertex_loss": [x["vertex"] for x in h],
            "laplacian_loss": [x["laplacian"] for x in h],
        }
        val = [x for x in h if x.get("val")]
        if val:
            curves[f"{r['label']} (validation)"] = {"epoch": [x["epoch"] for x in val],
                                                    "val_mpvpe_mm": [x["val"]["mpvpe"] for x in val]}
    return curves


def _machine() -> str:
    dev = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no GPU"
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, torch {torch.__version__}, {dev}"


def compare(preset: str = "cpu", *, data: str | os.PathLike = "data/synth", out: str | os.PathLike = "reports",
            runs_dir: str | os.PathLike = "runs", models: Iterable[str] = MODELS, splits: Iterable[str] = SPLITS,
            train_missing: bool = True, overrides: Mapping[str, Any] | None = None, progress: bool = True,
            blueprint: Blueprint | None = None, eval_limit: int | None = None, notes: Iterable[str] = ()) -> dict[str, Any]:
    """Train (or load) each model with ``preset``, evaluate, and write Tables 1-3 (see the module docstring).

    Returns ``{"tables", "runs", "paths", "meta", "curves"}``.
    """
    data = Path(data)
    if not data.is_dir():
        raise FileNotFoundError(f"data directory {data} not found; generate it with `eqhand data synth --out {data}`")
    models = list(models)
    unknown = [m for m in models if m not in MODELS and blueprint is None]
    if unknown:
        raise UsageError(f"unknown models {unknown}", expected=f"some of {list(MODELS)}", fix="e.g. --models emlp mlp")
    blueprint = resolve(blueprint)
    splits = list(splits)
    results: dict[str, Any] = {}
    with hold_folder(out, option="--out"):  # one writer of the tables; each run folder is held while it is used
        for name in models:
            cfg = get_preset(preset, name, **dict(overrides or {}))
            run_dir = Path(runs_dir) / preset / name
            with hold_folder(run_dir, option="--runs"):
                results[name] = _run_model(name, cfg, data=data, run_dir=run_dir, splits=splits,
                                           train_missing=train_missing, progress=progress, blueprint=blueprint,
                                           eval_limit=eval_limit)
        tables = build_tables(results)
        meta = {"preset": preset, "data": str(data), "machine": _machine(), "models": models,
                "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "splits": splits,
                "notes": list(notes)}
        paths = write_tables(tables, meta, out, results)
    return {"tables": tables, "runs": results, "paths": paths, "meta": meta, "curves": training_curves(results)}
