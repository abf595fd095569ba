"""``python -m eqhand.apps.demo`` (what ``make demo`` runs): the paper's comparison on synthetic data.

1. The synthetic data under ``data/synth`` (``eqhand data synth``: 500 training and 83 validation
   hands at 256 x 256 plus the rotated validation sets; resumes an interrupted generation). The
   ``cpu`` preset reads it block-averaged to 64 x 64 (exact, commutes with 90-degree rotations).
2. EMLP, MLP and GNN trained with the ``cpu`` preset (resuming from ``runs/cpu/<model>/latest.pt``)
   and evaluated. With ``jobs`` > 1 (default: one per core, at most 2) the models train at the same
   time in ``jobs`` worker processes of ``cores / jobs`` torch threads each, the work split into
   lanes of about equal cost (EMLP alone; MLP then GNN): the same epochs, images and settings, no
   oversubscription, and no OpenMP synchronisation inside a step (one thread per process). With
   ``jobs=1`` they train one after the other on all threads, and the GNN is skipped when the time
   budget would not allow it. The thread count changes float rounding (reduction order), so the
   numbers of a ``jobs=2`` run differ in rounding from a ``jobs=1`` run; each is reproducible.
3. Each evaluated on the fixed and rotated validation sets (cached per checkpoint).
4. Tables 1-3 under ``reports/`` (Markdown, CSV, JSON), the end-to-end equivariance check of each
   trained model, overlays of the models' meshes on a rotated validation image, all merged into
   ``reports/results.json`` (the ``training``, ``meshes`` and the demo's ``checks``) and rendered to
   ``reports/index.html`` by ``eqcheck.report.render``.

The expected outcome (the paper's effect): the EMLP's rotated error close to its fixed error (ratio
near 1), the baselines' rotated error many times their fixed error. Every step resumes, so an
interrupted demo continues where it stopped when run again.
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from eqhand.apps.demo_timing import format_breakdown, lane_breakdown
from eqhand.registry import MODEL_NAMES
from eqhand.errors import UsageError

__all__ = ["main", "run_demo"]

#: The demo's own time budget (``make demo``'s 15 minutes less about 3 for ``make setup`` on a fresh
#: machine): the GNN is skipped when it would not fit.
DEFAULT_BUDGET_S = 12 * 60
#: Relative training cost of one model at the ``cpu`` preset (measured step times, docs/PERFORMANCE.md),
#: used only to split the models into lanes of about equal cost.
LANE_COST = {"emlp": 2.5, "gnn": 1.1, "mlp": 1.0}


def _log(msg: str) -> None:
    print(f"[demo {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def ensure_data(data_dir: Path, size: int | None, n_train: int | None, n_val: int | None, seed: int) -> None:
    """Generate the synthetic dataset with ``eqhand data synth`` (it resumes; a finished set is kept)."""
    from eqhand.apps.cli import main as cli_main

    argv = ["data", "synth", "--out", str(data_dir), "--seed", str(seed)]
    if size is not None:
        argv += ["--size", str(size)]
    if n_train is not None:
        argv += ["--n-train", str(n_train)]
    if n_val is not None:
        argv += ["--n-val", str(n_val)]
    rc = cli_main(argv)
    if rc:
        raise RuntimeError(f"`eqhand {' '.join(argv)}` failed with status {rc}")


def _equivariance_checks(runs: dict[str, Any], data_dir: Path) -> list[dict[str, Any]]:
    """End-to-end check of each trained model on 4 validation images, through eqcheck.

    C4 (multiples of 90 degrees: exact pixel permutations, the pass/fail verdict) and C8 (adds the
    45-degree elements, which interpolate: measured against eqcheck's approximate tolerance).
    """
    import torch

    from eqcheck.actions import ImageToMesh
    from eqcheck.check import check_equivariance
    from eqcheck.groups import C

    from eqhand.data.resize import resize_images
    from eqhand.data.splits import open_split
    from eqhand.inference import model_from_checkpoint

    checks = []
    for r in runs.values():
        model, ck = model_from_checkpoint(Path(r["run_dir"]) / "latest.pt", device="cpu")
        size = ck["train_config"]["image_size"]
        val = open_split(data_dir, "val", size=size)
        x = resize_images(torch.stack([torch.as_tensor(val[i]["image"]).float() for i in range(min(4, len(val)))]),
                          size)
        for n in (4, 8):
            law = ImageToMesh(C(n))
            res = check_equivariance(model, x, law.image, law.points, record=False, model=r["label"],
                                     stage="end to end",
                                     name=f"{r['label']} trained ({ck['train_config']['preset']} preset): "
                                          f"image -> mesh, C{n}")
            d = res.to_json()
            d["test"] = "eqhand.apps.demo"
            # C4 elements are exact pixel permutations: the EMLP must pass, the baselines are the
            # negative controls (C8 contains the same quarter turns, so they fail there too). The
            # EMLP's 45-degree elements interpolate: measured, no expectation.
            if r["model"] != "emlp":
                d["expected"] = "failed"
            else:
                d["expected"] = "passed" if n == 4 else None
            checks.append(d)
            worst = d.get("worst") or {}
            _log(f"{r['label']}: end-to-end check C{n}: {d.get('status')} (worst {worst.get('label')}: "
                 f"rel_max {worst.get('rel_max')})")
    return checks


#: Hands and angles of the demo's exact-input checks and curves (validation hands 0-2, 64 px).
RENDERED_HANDS = (0, 1, 2)
CURVE_ANGLES = tuple(range(0, 361, 15))


def _rendered_hand_checks(runs: dict[str, Any]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Each trained model on validation hands drawn at every angle (exact inputs: nothing interpolated).

    Returns ``(checks, curves)``: per model one C8 check on hand 0 (quarter turns at rounding, the
    odd multiples of 45 degrees under eqcheck's labelled fallback bound: the EMLP is expected to
    pass, the baselines to fail), and the error-versus-angle curve (0-360 degrees in 15-degree
    steps, mean over :data:`RENDERED_HANDS`) that shows a C8 model apart from the others.
    """
    import torch

    from eqcheck.actions import ImageToMesh
    from eqcheck.groups import C
    from eqcheck.inputs import check_rendered
    from eqcheck.inputs.refinement import FALLBACK_BOUND

    from eqhand.data.rendered_turns import turning_hand
    from eqhand.data.rotated import rz_camera
    from eqhand.inference import model_from_checkpoint

    checks, curves = [], []
    law = ImageToMesh(C(8))
    for r in runs.values():
        model, ck = model_from_checkpoint(Path(r["run_dir"]) / "latest.pt", device="cpu")
        size = int(ck["train_config"]["image_size"])
        hands = [turning_hand(size, index=i) for i in RENDERED_HANDS]
        res = check_rendered(model, lambda g: hands[0](g).float(), law.points, list(range(8)), group=C(8),
                             rtol=FALLBACK_BOUND, record=False, model=r["label"], stage="end to end",
                             name=f"{r['label']} trained: hand rendered at each C8 angle -> mesh "
                                  f"(exact inputs; 45 degrees: fallback bound {FALLBACK_BOUND})")
        d = res.to_json()
        d["test"] = "eqhand.apps.demo"
        d["expected"] = "passed" if r["model"] == "emlp" else "failed"
        checks.append(d)
        errs = []
        with torch.no_grad():
            base = [model(h(0).float()) for h in hands]
            for a in CURVE_ANGLES:
                e = [float((model(h(a).float()) - b @ rz_camera(a, torch.float32).T).norm() / b.norm())
                     for h, b in zip(hands, base)]
                errs.append(sum(e) / len(e))
        curves.append({"name": "trained model error vs angle", "model": r["label"], "stage": "end to end",
                       "dtype": "float32", "angles_deg": list(CURVE_ANGLES), "rel_error": errs, "test": "eqhand.apps.demo",
                       "inputs": f"validation hands {list(RENDERED_HANDS)} rendered at each angle (exact by "
                                 f"construction, {size} px), mean over hands; trained models"})
        _log(f"{r['label']}: rendered hands, C8: {d.get('status')}; error at 45 degrees "
             f"{errs[CURVE_ANGLES.index(45)]:.3f}, at 90 degrees {errs[CURVE_ANGLES.index(90)]:.2g}")
    return checks, curves


def _mesh_pictures(runs: dict[str, Any], data_dir: Path) -> list[dict[str, Any]]:
    """For each model: its mesh over a validation image rotated by 90 degrees, next to the truth."""
    import torch
    from PIL import Image

    from eqhand.data.resize import resize_images
    from eqhand.data.splits import open_split
    from eqhand.apps.predict import overlay
    from eqhand.hand.mesh import template_mesh
    from eqhand.inference import model_from_checkpoint

    faces = template_mesh().faces
    ds = open_split(data_dir, "val_rot90")
    sample = ds[0]
    img_t = torch.as_tensor(sample["image"]).float()
    pil = Image.fromarray((img_t.permute(1, 2, 0).clamp(0, 1).numpy() * 255).astype("uint8")).resize((256, 256))
    out = []
    for r in runs.values():
        model, ck = model_from_checkpoint(Path(r["run_dir"]) / "latest.pt", device="cpu")
        with torch.no_grad():
            pred = model(resize_images(img_t[None], ck["train_config"]["image_size"]))[0]
        cam = ck.get("extra", {}).get("camera") or None
        pic = Image.new("RGB", (512, 256))
        pic.paste(overlay(pil, sample["vertices"], faces, cam), (0, 0))
        pic.paste(overlay(pil, pred, faces, cam), (256, 0))
        buf = io.BytesIO()
        pic.save(buf, format="PNG")
        err = float((pred - torch.as_tensor(sample["vertices"])).norm(dim=-1).mean())
        out.append({"model": r["label"],
                    "caption": f"{r['label']} on a validation hand rotated by 90°: truth (left), prediction (right); "
                               f"mesh error {err:.1f} mm.",
                    "png_base64": base64.b64encode(buf.getvalue()).decode("ascii")})
    return out


def _merge_results(path: Path, training: dict, checks: list[dict], meshes: list[dict],
                   curves: list[dict] | None = None) -> dict:
    results: dict[str, Any] = {}
    if path.is_file():
        try:
            results = json.loads(path.read_text())
        except json.JSONDecodeError:
            results = {}
    if results.get("schema") != "eqcheck.results/1":
        results = {"schema": "eqcheck.results/1", "checks": []}
    results["created"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    results["checks"] = [c for c in results.get("checks", []) if c.get("test") != "eqhand.apps.demo"] + checks
    results["meshes"] = meshes
    results["curves"] = [c for c in results.get("curves", []) if c.get("test") != "eqhand.apps.demo"] + list(curves or [])
    results["training"] = training
    return results


def default_jobs() -> int:
    """One training process per core, at most 2 (the demo's 3 models split into 2 lanes of equal cost)."""
    return max(1, min(2, os.cpu_count() or 1))


def split_lanes(models: Sequence[str], jobs: int) -> list[list[str]]:
    """The models in ``jobs`` lanes of about equal cost (longest first onto the least loaded lane)."""
    if jobs < 1:
        raise UsageError(f"expected jobs >= 1, got {jobs}")
    lanes: list[list[str]] = [[] for _ in range(min(jobs, len(models)))]
    load = [0.0] * len(lanes)
    for name in sorted(models, key=lambda m: -LANE_COST.get(m, 1.0)):
        i = load.index(min(load))
        lanes[i].append(name)
        load[i] += LANE_COST.get(name, 1.0)
    return [lane for lane in lanes if lane]


def _train_lanes(lanes: list[list[str]], *, data_dir: Path, runs_dir: Path, threads: int, overrides: dict | None,
                 poll_s: float = 15.0) -> dict[str, float]:
    """Train (and evaluate) each lane in its own process; returns each lane's wall time (s).

    A finished lane is noticed within a second (the progress line is printed every ``poll_s``).
    """
    from eqhand.run_log import read_log

    procs = []
    for k, lane in enumerate(lanes):
        argv = [sys.executable, "-m", "eqhand.apps.demo", "--worker", "--threads", str(threads), "--data", str(data_dir),
                "--runs", str(runs_dir), "--out", str(runs_dir / f".lane{k}-reports"), "--models", *lane]
        for opt in ("epochs", "precision"):
            argv += [f"--{opt}", str(overrides[opt])] if (overrides or {}).get(opt) else []
        env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
        procs.append((lane, subprocess.Popen(argv, env=env), time.perf_counter()))
        _log(f"2/4 lane {k + 1}/{len(lanes)}: {', '.join(lane)} ({threads} thread(s))")
    seconds: dict[str, float] = {}
    said, last_line = "", time.perf_counter()
    while len(seconds) < len(procs):
        time.sleep(1.0)
        for lane, proc, start in procs:
            key = "+".join(lane)
            if key in seconds or proc.poll() is None:
                continue
            seconds[key] = time.perf_counter() - start
            if proc.returncode:
                for _, other, _ in procs:
                    if other.poll() is None:
                        other.terminate()
                raise RuntimeError(f"the training lane {key} failed with status {proc.returncode} (its output is above); "
                                   f"run it alone with `python -m eqhand.apps.demo --jobs 1 --models {' '.join(lane)}`")
            _log(f"lane {key} done in {seconds[key]:.0f} s")
        if time.perf_counter() - last_line < poll_s:
            continue
        last_line = time.perf_counter()
        progress = []
        for lane, proc, _ in procs:
            for name in lane:
                hist = read_log(runs_dir / "cpu" / name)
                if hist:
                    progress.append(f"{name} epoch {hist[-1]['epoch']}")
        line = ", ".join(progress)
        if line and line != said and len(seconds) < len(procs):
            _log(f"training: {line} (of {_epochs_of(overrides)})")
            said = line
    return seconds


def _epochs_of(overrides: dict | None) -> int:
    from eqhand.presets import get_preset

    return int((overrides or {}).get("epochs") or get_preset("cpu", "emlp").epochs)


def _precision_line(precision: str) -> str:
    """One line: the training precision, and what ``--precision auto`` would pick on this CPU and why."""
    from eqhand.precision import resolve_precision

    auto, why = resolve_precision("auto", "cpu")
    return f"training precision {precision} (--precision); auto would be {auto} here: {why}"


def _worker(models: Sequence[str], *, data_dir: Path, runs_dir: Path, out: Path, threads: int,
            overrides: dict | None) -> int:
    """One lane: train and evaluate ``models`` one after the other on ``threads`` threads."""
    import torch

    from eqhand.apps.compare import compare

    torch.set_num_threads(threads)
    compare("cpu", data=data_dir, out=out, runs_dir=runs_dir, models=list(models), overrides=overrides, progress=False)
    return 0


def run_demo(*, data_dir: Path = Path("data/synth"), runs_dir: Path = Path("runs"), out: Path = Path("reports"),
             budget_s: float = DEFAULT_BUDGET_S, models: Sequence[str] | None = None, overrides: dict | None = None,
             n_train: int | None = None, n_val: int | None = None, seed: int = 0, progress: bool = True,
             data_size: int | None = None, jobs: int | None = None) -> dict:
    """The demo (see the module docstring); returns the comparison's result and the timings."""
    from eqhand.apps.compare import compare
    from eqhand.evaluate import write_json

    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    _log(f"1/4 synthetic data in {data_dir}")
    ensure_data(data_dir, data_size, n_train, n_val, seed)
    timings["data_s"] = time.perf_counter() - t0

    wanted = list(models) if models else list(MODEL_NAMES)
    jobs = default_jobs() if jobs is None else jobs
    _log(_precision_line((overrides or {}).get("precision") or "fp32"))
    done: dict[str, Any] = {}
    result: dict[str, Any] = {}
    lane_rows: list[dict[str, Any]] = []
    if jobs > 1 and len(wanted) > 1:
        lanes = split_lanes(wanted, jobs)
        threads = max(1, (os.cpu_count() or 1) // len(lanes))
        t1 = time.perf_counter()
        lane_s = _train_lanes(lanes, data_dir=data_dir, runs_dir=runs_dir, threads=threads, overrides=overrides)
        timings.update({f"lane_{k}_s": v for k, v in lane_s.items()})
        timings["training_wall_s"] = time.perf_counter() - t1
        result = compare("cpu", data=data_dir, out=out, runs_dir=runs_dir, models=wanted, overrides=overrides,
                         progress=progress)  # every run finished and evaluated: loads them, writes the tables
        lane_rows = lane_breakdown(lanes, lane_s, result["runs"])
        _log("lanes, wall seconds per part (outside steps: lane wall / sum of steps - 1):\n"
             + format_breakdown(lane_rows))
        for name, r in result["runs"].items():
            timings[f"{name}_train_s"] = r["train_seconds_total"]
            cache = Path(r["run_dir"]) / "eval.json"
            if cache.is_file():
                timings[f"{name}_eval_s"] = json.loads(cache.read_text()).get("seconds")
        wanted = []
    for name in wanted:
        elapsed = time.perf_counter() - t0
        if name == "gnn" and models is None and "mlp" in done:
            est = 1.5 * done["mlp"]["seconds"]
            if elapsed + est > budget_s:
                _log(f"skipping the GNN: {elapsed:.0f} s used, about {est:.0f} s more needed, budget {budget_s:.0f} s")
                continue
        _log(f"2/4 {name}: train (cpu preset) and evaluate")
        t1 = time.perf_counter()
        result = compare("cpu", data=data_dir, out=out, runs_dir=runs_dir, models=[*done, name],
                         overrides=overrides, progress=progress)
        done[name] = {"seconds": time.perf_counter() - t1}
        timings[f"{name}_s"] = done[name]["seconds"]

    _log("3/4 equivariance checks and mesh pictures")
    t2 = time.perf_counter()
    checks = _equivariance_checks(result["runs"], data_dir)
    rendered, curves = _rendered_hand_checks(result["runs"])
    checks += rendered
    try:
        meshes = _mesh_pictures(result["runs"], data_dir)
    except Exception as exc:  # noqa: BLE001 - a picture must not sink the demo's tables
        _log(f"mesh pictures failed ({type(exc).__name__}: {exc}); continuing without them")
        meshes = []
    timings["checks_s"] = time.perf_counter() - t2

    _log("4/4 report")
    # the report adds rotated / fixed itself; the full tables are in tables-cpu.{md,csv,json}
    shown = {"table1": ("vertex_loss", "laplacian_loss", "epochs"),
             "table2": ("fixed_mm", "rotated_mm", "rot45_mm", "fixed_pa_mm", "rot90_pa_mm", "fixed_f5", "fixed_f15",
                        "fixed_mpjpe_mm", "rotated_mpjpe_mm", "fixed_pa_mpjpe_mm", "fixed_auc", "fixed_orient_deg"),
             "table3": ("encoder", "reshaper", "decoder", "total")}
    tables = {k: {m: {c: row[c] for c in shown[k] if c in row} for m, row in t.items()}
              for k, t in result["tables"].items()}
    training = {"preset": "cpu", "dataset": f"synthetic ({data_dir})", "tables": tables, "curves": result["curves"]}
    results = _merge_results(out / "results.json", training, checks, meshes, curves)
    write_json(results, out / "results.json")
    from eqcheck.report import render  # jinja2 and matplotlib: only when the report is drawn

    html = render(results, out)
    timings["total_s"] = time.perf_counter() - t0
    summary = {"timings": timings, "lanes": lane_rows, "tables": result["tables"], "html": str(html) if html else None,
               "paths": {k: str(v) for k, v in result["paths"].items()}}
    write_json(summary, out / "demo.json")
    print(Path(result["paths"]["markdown"]).read_text())
    t2tab = result["tables"]["table2"]
    for lab, row in t2tab.items():
        if row["fixed_mm"] is not None and row["rotated_mm"] is not None:
            _log(f"{lab}: fixed {row['fixed_mm']:.2f} mm, rotated {row['rotated_mm']:.2f} mm "
                 f"(ratio {row['ratio']:.2f})")
        if row.get("fixed_mpjpe_mm") is not None and row.get("rotated_mpjpe_mm") is not None:
            _log(f"{lab} joints: MPJPE fixed {row['fixed_mpjpe_mm']:.2f} mm, rotated {row['rotated_mpjpe_mm']:.2f} mm; "
                 f"PA-MPJPE {row['fixed_pa_mpjpe_mm']:.2f} mm; AUC 20-50 {row['fixed_auc']:.3f}; "
                 f"orientation {row['fixed_orient_deg']:.1f} deg")
    _log(f"done in {timings['total_s']:.0f} s; report: {html or out}")
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m eqhand.apps.demo", description=__doc__.split("\n\n")[0])
    p.add_argument("--data", type=Path, default=Path("data/synth"), help="dataset directory (default data/synth)")
    p.add_argument("--data-size", type=int, help="image size to generate (default: the data command's, 256)")
    p.add_argument("--runs", type=Path, default=Path("runs"), help="run directories (default runs/)")
    p.add_argument("--out", type=Path, default=Path("reports"), help="report directory (default reports/)")
    p.add_argument("--budget-min", type=float, default=DEFAULT_BUDGET_S / 60,
                   help="time budget in minutes; the GNN is skipped when it would not fit (default 12: "
                        "make demo's 15 less the set-up)")
    p.add_argument("--models", nargs="+", choices=MODEL_NAMES,
                   help="models to train (default emlp, mlp, and gnn if the budget allows)")
    p.add_argument("--epochs", type=int, help="override the cpu preset's epochs")
    p.add_argument("--precision", choices=("auto", "bf16", "fp32"), default="fp32",
                   help="training precision (default fp32; auto = bf16 where the CPU has native bf16)")
    p.add_argument("--n-train", type=int, help="training samples to generate (default: the data command's)")
    p.add_argument("--n-val", type=int, help="validation samples to generate (default: the data command's)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--jobs", type=int, default=None,
                   help="training processes running at the same time (default: one per core, at most 2; 1 = one "
                        "model after the other on all threads)")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--threads", type=int, default=1, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    overrides = {k: v for k, v in (("epochs", a.epochs), ("precision", a.precision)) if v}
    if a.jobs is not None and a.jobs < 1:
        p.error(f"--jobs must be >= 1, got {a.jobs}")
    if a.worker:
        return _worker(a.models or [], data_dir=a.data, runs_dir=a.runs, out=a.out, threads=a.threads,
                       overrides=overrides)
    run_demo(data_dir=a.data, runs_dir=a.runs, out=a.out, budget_s=a.budget_min * 60, models=a.models,
             overrides=overrides, n_train=a.n_train, n_val=a.n_val, progress=not a.no_progress, data_size=a.data_size,
             jobs=a.jobs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
