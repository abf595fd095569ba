"""``eqhand real --data REAL`` (``make real REAL=...``): the real-photo protocol in one command.

For each model (EMLP, MLP, GNN):

1. **synth**: the pre-training world (:data:`eqhand.presets.REAL_PRETRAINING_DATA`: the ``realcrops``
   world, seed 0) under ``--synth`` (``eqhand data synth``; an interrupted generation resumes).
2. **pretrain**: the ``real-pretrain`` schedule on it -> ``RUNS/pretrain/MODEL``.
3. **finetune**: the ``real`` schedule on the target's 500 training photos, joints only, from the
   pre-trained weights -> ``RUNS/finetune/MODEL``.
4. **evaluate**: the joint regressor adapted on the training split, then MPJPE, PA-MPJPE and AUC on
   the 83 validation photos fixed, turned by 90/180/270 degrees and at every 45 degrees, and the
   45-degree cost split into the interpolation's share and the model's
   (:mod:`eqhand.apps.real_eval`), cached per checkpoint in ``RUNS/finetune/MODEL/real-eval.json``.
5. **grids**, **report**: ``OUT/`` (default ``reports/real``): Table 2 in joints beside the paper's numbers
   (``table2.md``, ``table2.csv``), ``results.json``, a picture grid of the validation photos per
   model, fixed and at 90 degrees, and ``index.html`` (:mod:`eqhand.apps.real_report`).

``REAL`` is Ge et al.'s set in its public layout, or a synthetic dataset folder standing in for it
(the proxy of docs/TRAINING.md). Every part resumes: a finished run, evaluation or dataset is kept,
an interrupted one continues (``train --resume``'s exactness); the time of each part is printed and
written to ``OUT/results.json``. Training uses ``--threads`` torch threads (default: one per core, at
most 2); timings depend on the machine's load, and the report says so.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from eqhand.registry import MODEL_NAMES

__all__ = ["RealSettings", "run_real", "register", "main", "PROTOCOL_VERSION"]

#: Bumped when the evaluation of a checkpoint would give other numbers (the cache is keyed by it).
PROTOCOL_VERSION = 2


@dataclass
class RealSettings:
    """Everything ``eqhand real`` takes (see the module docstring); overrides are TrainConfig fields."""

    data: Path
    runs: Path = Path("runs/real")
    out: Path = Path("reports/real")
    synth: Path = Path("data/real-pretrain")
    models: tuple[str, ...] = MODEL_NAMES
    pretrain_overrides: dict[str, Any] = field(default_factory=dict)
    finetune_overrides: dict[str, Any] = field(default_factory=dict)
    synth_hands: int | None = None
    synth_val: int | None = None
    threads: int | None = None
    progress: bool = True
    grids: bool = True


def _log(msg: str) -> None:
    print(f"[real {time.strftime('%H:%M:%S')}] {msg}", flush=True)


@contextmanager
def _part(name: str, times: dict[str, float]) -> Iterator[None]:
    t0 = time.perf_counter()
    _log(f"{name} ...")
    try:
        yield
    finally:
        times[name] = round(time.perf_counter() - t0, 1)
        _log(f"{name}: {times[name]:.1f} s")


def ensure_synth(s: RealSettings) -> Path:
    """The pre-training dataset (generated, or resumed, by ``eqhand data synth``)."""
    from eqhand.data.storage import generate_dataset
    from eqhand.data.synthetic import SynthConfig
    from eqhand.presets import REAL_PRETRAINING_DATA as D

    done = s.synth / "dataset.json"
    if done.is_file():
        return s.synth
    config = SynthConfig.named(D["world"], size=D["size"])
    generate_dataset(s.synth, n_train=s.synth_hands or D["n_train"], n_val=s.synth_val or D["n_val"], seed=D["seed"],
                     config=config, workers=1, progress=s.progress)
    return s.synth


def _finished(run_dir: Path, cfg: Any) -> bool:
    """Whether ``run_dir/latest.pt`` is the last epoch of a run with ``cfg``'s settings."""
    from eqhand.checkpoint import load_checkpoint

    latest = run_dir / "latest.pt"
    if not latest.is_file():
        return False
    ck = load_checkpoint(latest)
    same = {k: v for k, v in ck["train_config"].items() if k in cfg.to_dict()} == cfg.to_dict()
    return bool(same and ck["epoch"] >= cfg.epochs)


def ensure_trained(cfg: Any, run_dir: Path, s: RealSettings, **train_kw: Any) -> Path:
    """Train (or resume, or keep) one run; returns its final checkpoint ``latest.pt``."""
    from eqhand.train import train

    if not _finished(run_dir, cfg):
        train(cfg, out_dir=run_dir, resume=True, progress=s.progress, **train_kw)
    return run_dir / "latest.pt"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def evaluate_run(model_name: str, checkpoint: Path, s: RealSettings) -> dict[str, Any]:
    """Adapted regressor + every view (module docstring), cached in ``real-eval.json`` beside the run."""
    import numpy as np

    from eqcheck.util.atomic import atomic_write_bytes, atomic_write_text
    from eqhand.apps.real_eval import (adapt_joint_regressor, evaluation_sets, joint_results, split_45,
                                       training_set)
    from eqhand.inference import model_from_checkpoint
    from eqhand.hand.joints import regressor_for_checkpoint

    key = {"protocol": PROTOCOL_VERSION, "checkpoint_sha256": _sha256(checkpoint),
           "target": str(Path(s.data).resolve())}
    cache = checkpoint.parent / "real-eval.json"
    if cache.is_file():
        old = json.loads(cache.read_text(encoding="utf-8"))
        if old.get("key") == key and Path(old.get("predictions", "")).is_file():
            return old
    model, ck = model_from_checkpoint(checkpoint)
    size = int(ck["train_config"]["image_size"])
    adapted, residual = adapt_joint_regressor(model, training_set(s.data, size), size, ck["topology_hash"])
    sets = evaluation_sets(s.data, size=size)
    results, kept = joint_results(model, sets, size, {"adapted": adapted, "saved": regressor_for_checkpoint(ck)},
                                  keep=("val", "val_rot90"))
    pred_path = checkpoint.parent / "real-predictions.npz"
    buf = io.BytesIO()
    np.savez_compressed(buf, fixed=kept["val"], rot90=kept["val_rot90"])
    atomic_write_bytes(pred_path, buf.getvalue())
    out = {"key": key, "predictions": str(pred_path), "model": model_name, "epoch": ck["epoch"], "image_size": size, "results": results,
           "split45": {name: split_45(r) for name, r in results.items()}, "adapted_residual": residual,
           "adapted_regressor": adapted.to_dict()}
    atomic_write_text(cache, json.dumps(out, indent=1) + "\n")
    return out


def _handedness(s: RealSettings) -> dict[str, Any] | None:
    """The left/right classifier on the validation photos, against the side the joints tell (a diagnostic)."""
    import torch

    from eqhand.apps.real_eval import validation_set
    from eqhand.data.rotated import Rotated90
    from eqhand.handedness_classifier import classify_hand

    try:
        val = validation_set(s.data)
        out: dict[str, Any] = {}
        for name, ds in (("fixed", val), ("rot90", Rotated90(val, 1))):
            samples = [ds[i] for i in range(len(ds))]
            got = classify_hand(torch.stack([x["image"] for x in samples]))
            right = sum(d.is_left == bool(x["is_left"]) for d, x in zip(got, samples))
            out[name] = {"accuracy": right / len(samples), "count": len(samples),
                         "left_photos": sum(bool(x["is_left"]) for x in samples),
                         "mean_confidence": sum(d.confidence for d in got) / len(got)}
        return out
    except FileNotFoundError as exc:  # no shipped weights: the diagnostic is skipped, with the reason
        _log(f"handedness diagnostic skipped: {exc}")
        return None


def run_real(s: RealSettings) -> dict[str, Any]:
    """The protocol of the module docstring; returns what ``results.json`` holds."""
    import torch

    from eqhand.apps.real_eval import target_kind, training_set
    from eqhand.apps.real_report import make_grids, write_report
    from eqhand.presets import get_preset

    kind = target_kind(s.data)
    torch.set_num_threads(s.threads or min(2, os.cpu_count() or 1))
    times: dict[str, float] = {}
    t_all = time.perf_counter()
    with _part("synth", times):
        synth = ensure_synth(s)
    runs: dict[str, dict[str, Any]] = {}
    for m in s.models:
        pre_cfg = get_preset("real-pretrain", m, **s.pretrain_overrides)
        ft_cfg = get_preset("real", m, **s.finetune_overrides)
        with _part(f"pretrain {m}", times):
            pre = ensure_trained(pre_cfg, s.runs / "pretrain" / m, s, data=synth)
        with _part(f"finetune {m}", times):
            ft = ensure_trained(ft_cfg, s.runs / "finetune" / m, s, train_set=training_set(s.data, ft_cfg.image_size),
                                val_set=None, init_checkpoint=pre)
        with _part(f"evaluate {m}", times):
            runs[m] = evaluate_run(m, ft, s)
        runs[m]["pretrain_config"], runs[m]["finetune_config"] = pre_cfg.to_dict(), ft_cfg.to_dict()
    with _part("handedness", times):
        hands = _handedness(s)
    with _part("grids", times):
        figures = make_grids(runs, s.data, s.out) if s.grids else []
    times["total"] = round(time.perf_counter() - t_all, 1)
    meta = {"target": str(s.data), "kind": kind, "models": list(s.models), "times_s": dict(times),
            "threads": torch.get_num_threads(), "load_average": [round(x, 2) for x in os.getloadavg()]}
    with _part("report", times):  # the text files: a fraction of a second, printed, not in the files
        paths = write_report(runs, meta, s.out, hands=hands, figures=figures)
    _log("times: " + ", ".join(f"{k} {v:.0f} s" for k, v in times.items()))
    _log("written: " + ", ".join(str(p) for p in paths.values()))
    return {"runs": runs, "meta": meta, "paths": {k: str(v) for k, v in paths.items()}}


def _settings_json(text: str, option: str) -> dict[str, Any]:
    from eqhand.errors import UsageError

    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{option}: not JSON ({exc})", fix=f"e.g. {option} '{{\"epochs\": 2}}'") from None
    if not isinstance(value, dict):
        raise UsageError(f"{option}: expected a JSON object of TrainConfig fields", found=type(value).__name__)
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``eqhand real`` (also ``python -m eqhand.apps.real``)."""
    p.add_argument("--data", required=True, type=Path,
                   help="Ge et al.'s real-world set (params.mat, pose_gt.mat, images/) or a synthetic stand-in")
    p.add_argument("--runs", type=Path, default=Path("runs/real"), help="run folders (default runs/real)")
    p.add_argument("--out", type=Path, default=Path("reports/real"), help="report folder (default reports/real)")
    p.add_argument("--synth", type=Path, default=Path("data/real-pretrain"),
                   help="pre-training dataset folder (generated when absent; default data/real-pretrain)")
    p.add_argument("--models", nargs="+", choices=MODEL_NAMES, default=list(MODEL_NAMES))
    p.add_argument("--pretrain-set", default="{}", metavar="JSON", help="overrides of the real-pretrain schedule")
    p.add_argument("--finetune-set", default="{}", metavar="JSON", help="overrides of the real schedule")
    p.add_argument("--synth-hands", type=int, help="pre-training hands (default: the protocol's)")
    p.add_argument("--synth-val", type=int, help="pre-training validation hands (default: the protocol's)")
    p.add_argument("--threads", type=int, help="torch threads (default: one per core, at most 2)")
    p.add_argument("--no-grids", action="store_true", help="skip the picture grids")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_cmd_real)


def register(sub: Any) -> None:
    """Add ``eqhand real`` to the CLI's subcommands."""
    add_arguments(sub.add_parser("real", help="the real-photo protocol: pre-train, fine-tune on joints, evaluate, "
                                              "report", description=(__doc__ or "").split("\n\n")[0]))


def _cmd_real(args: argparse.Namespace) -> int:
    s = RealSettings(data=args.data, runs=args.runs, out=args.out, synth=args.synth, models=tuple(args.models),
                     pretrain_overrides=_settings_json(args.pretrain_set, "--pretrain-set"),
                     finetune_overrides=_settings_json(args.finetune_set, "--finetune-set"),
                     synth_hands=args.synth_hands, synth_val=args.synth_val, threads=args.threads,
                     progress=not args.no_progress, grids=not args.no_grids)
    res = run_real(s)
    print(Path(res["paths"]["table"]).read_text(encoding="utf-8"))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m eqhand.apps.real ...``: the same as ``eqhand real ...`` (one error line, status 2, for a
    user's mistake)."""
    import sys

    from eqhand.errors import report_error

    p = argparse.ArgumentParser(prog="python -m eqhand.apps.real", description=(__doc__ or "").split("\n\n")[0])
    add_arguments(p)
    args = p.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        return _cmd_real(args)
    except KeyboardInterrupt:
        print("eqhand real: interrupted; run the same command again to continue where it stopped", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the boundary, as eqhand's CLI
        return report_error("eqhand real", exc, bool(os.environ.get("EQHAND_DEBUG")))


if __name__ == "__main__":
    raise SystemExit(main())
