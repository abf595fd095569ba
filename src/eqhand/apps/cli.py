"""The ``eqhand`` command line: data, real, train, eval, compare, predict, params.

``main(argv=None) -> int``; ``eqhand SUBCOMMAND --help`` explains every option. Distributed
training: ``torchrun --nproc-per-node=N -m eqhand.apps.cli train ...`` (gloo on CPU, nccl on CUDA).
One error boundary (:func:`main`): an error the user can fix (an :class:`eqhand.errors.EqhandError`
such as a missing file, a mismatched checkpoint, a file that is not an image, or an environment
``OSError`` such as a folder that cannot be written) prints one ``eqhand: error: ...`` line and
exits with status 2. Any other exception is a bug: one ``eqhand: internal error`` line asking for a
report, status 1; ``eqhand --debug ...`` (or ``EQHAND_DEBUG=1``) shows the traceback instead.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import sys
import types
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from eqhand import __version__
from eqhand.apps import parameters
from eqhand.apps.terminal import ascii_fallback
from eqhand.apps.real import register as register_real_command
from eqhand.data.commands import register as register_data_commands
from eqhand.errors import UsageError, report_error
from eqhand.folder_lock import hold_folder
from eqhand.presets import AUTHORS_CODE, PRECISIONS, TrainConfig, get_preset
from eqhand.registry import MODEL_NAMES, SCHEDULE_NAMES, SIZE_NAMES

__all__ = ["main", "build_parser"]

MODEL_CHOICES = MODEL_NAMES
PRESET_CHOICES = SCHEDULE_NAMES


def _parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    o: dict[str, Any] = {}
    for opt in ("epochs", "lr", "batch_size", "image_size", "seed", "laplacian_from_epoch", "max_steps",
                "max_train_samples", "num_workers", "model_preset", "val_every", "precision"):
        v = getattr(args, opt, None)
        if v is not None:
            o[opt] = v
    if getattr(args, "authors_code", False):
        for k, v in AUTHORS_CODE.items():
            o.setdefault(k, v)
    for item in getattr(args, "set", None) or []:
        if "=" not in item:
            raise UsageError(f"--set expects KEY=VALUE (e.g. --set lr_gamma=0.7), got {item!r}")
        k, v = item.split("=", 1)
        o[k.strip()] = _check_setting(k.strip(), _parse_value(v))
    return o


def _check_setting(key: str, value: Any) -> Any:
    """``value`` if it has the type of TrainConfig's field ``key``; else a UsageError naming both."""
    hints = typing.get_type_hints(TrainConfig)
    if key not in hints:
        raise UsageError(f"--set {key}=...: no training setting {key!r}",
                         expected=f"one of {sorted(f.name for f in dataclasses.fields(TrainConfig))}")
    hint = hints[key]
    allowed = typing.get_args(hint) if typing.get_origin(hint) in (typing.Union, types.UnionType) else (hint,)
    allowed = tuple(typing.get_origin(a) or a for a in allowed)
    ok = any(a is type(None) and value is None or
             a is float and isinstance(value, (int, float)) and not isinstance(value, bool) or
             a is int and isinstance(value, int) and not isinstance(value, bool) or
             a not in (float, int, type(None)) and isinstance(value, a) for a in allowed)
    if not ok:
        names = " or ".join("null" if a is type(None) else a.__name__ for a in allowed)
        raise UsageError(f"--set {key}={json.dumps(value)}: wrong type", expected=f"a JSON {names}",
                         found=f"a {type(value).__name__}", fix=f"e.g. --set {key}={json.dumps(getattr(TrainConfig(), key))}")
    return value


def _add_schedule_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("schedule overrides (default: the preset's value)")
    g.add_argument("--epochs", type=int, help="number of epochs")
    g.add_argument("--lr", type=float, help="Adam's initial learning rate (multiplied by lr_gamma, 0.5, every lr_step_epochs)")
    g.add_argument("--batch-size", type=int, help="global batch size (split over DDP ranks)")
    g.add_argument("--image-size", type=int, help="square input size; data of another size is resized")
    g.add_argument("--seed", type=int, help="random seed (runs are deterministic on CPU for a seed)")
    g.add_argument("--laplacian-from-epoch", type=int,
                   help="train with the vertex loss only for this many epochs first (the authors' code: 50)")
    g.add_argument("--authors-code", action="store_true",
                   help="use the authors' public code's settings: lr 1e-3 and the Laplacian loss from epoch 50")
    g.add_argument("--max-steps", type=int, help="stop after this many optimiser steps in total")
    g.add_argument("--max-train-samples", type=int, help="train on the first N training samples only")
    g.add_argument("--num-workers", type=int, help="DataLoader worker processes (seeded)")
    g.add_argument("--val-every", type=int, help="evaluate on the validation split every N epochs")
    g.add_argument("--precision", choices=PRECISIONS,
                   help="fp32 (default), bf16 (forward passes under bfloat16 autocast; weights, Adam, loss and "
                        "evaluation in float32) or auto (bf16 where the CPU has avx512_bf16 or amx_bf16, else fp32); "
                        "a resumed run keeps its precision")
    g.add_argument("--model-preset", choices=SIZE_NAMES, help="the model's size (default: the preset's)")
    g.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="any other TrainConfig field (JSON value), e.g. --set lr_gamma=0.7; repeatable")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="eqhand",
        description="Rotation-equivariant 3D hand meshes from RGB images: data, training, evaluation on fixed "
                    "and rotated validation sets, the paper's comparison tables, and prediction.",
    )
    parser.add_argument("--version", action="version", version=f"eqhand {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an unexpected error (also EQHAND_DEBUG=1)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    # data (eqhand.data.commands)
    register_data_commands(sub)
    # real (eqhand.apps.real: the real-photo protocol, `make real`)
    register_real_command(sub)

    # train
    p = sub.add_parser("train", help="train one model with a preset",
                       description="Train EMLP, MLP or GNN on a dataset directory. Writes OUT/log.jsonl, "
                                   "OUT/curves.png, OUT/latest.pt and OUT/best.pt. Under torchrun it trains "
                                   "data-parallel.")
    p.add_argument("--model", choices=MODEL_CHOICES, required=True, help="which model to train")
    p.add_argument("--preset", choices=PRESET_CHOICES, default="cpu",
                   help="training preset: 'paper' (Adam 1e-5 halved every 100 epochs, 1000 epochs, batch 8, 256 px) "
                        "or 'cpu' (minutes on 2 cores, 64 px); default cpu")
    p.add_argument("--data", required=True, type=Path, help="dataset directory with train/ and val/ (eqhand data synth)")
    p.add_argument("--out", type=Path, help="run directory (default runs/PRESET/MODEL)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/latest.pt exactly where it stopped")
    p.add_argument("--overwrite", action="store_true", help="start again even if OUT holds a run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar or per-epoch lines")
    p.add_argument("--split", default="train",
                   help="the split of DATA to train on (default train; Ge et al.'s real set: its 500-sample train split, "
                        "joints only when its meshes are absent)")
    p.add_argument("--init", type=Path, metavar="CHECKPOINT",
                   help="start from this checkpoint's weights (fine-tune, e.g. a synthetic-trained model on real data)")
    _add_schedule_options(p)
    p.set_defaults(func=_cmd_train)

    # eval
    p = sub.add_parser("eval", help="evaluate a checkpoint on the fixed and rotated validation sets",
                       description="MPVPE, PA-MPVPE, F@5mm and F@15mm on val, val_rot90/180/270 and val_rot45 "
                                   "(those present).")
    p.add_argument("checkpoint", type=Path, help="a .pt file written by eqhand train, or its run directory")
    p.add_argument("--data", required=True, type=Path, help="dataset directory")
    p.add_argument("--splits", nargs="+", help="splits to evaluate (default all present)")
    p.add_argument("--batch-size", type=int, default=32, help="evaluation batch size (default 32)")
    p.add_argument("--limit", type=int, help="evaluate the first N samples of each split only")
    p.add_argument("--json", type=Path, help="also write the results to this JSON file")
    p.set_defaults(func=_cmd_eval)

    # compare
    p = sub.add_parser("compare", help="train/load EMLP, MLP, GNN and write the paper's Tables 1-3",
                       description="Trains (or loads finished runs of) each model with one preset, evaluates fixed "
                                   "and rotated, and writes Tables 1-3 as Markdown, CSV and JSON beside the paper's.")
    p.add_argument("--preset", choices=PRESET_CHOICES, default="cpu", help="training preset for all models")
    p.add_argument("--data", type=Path, default=Path("data/synth"), help="dataset directory (default data/synth)")
    p.add_argument("--out", type=Path, default=Path("reports"), help="where the tables go (default reports/)")
    p.add_argument("--runs", type=Path, default=Path("runs"), help="run directories RUNS/PRESET/MODEL (default runs/)")
    p.add_argument("--models", nargs="+", choices=MODEL_CHOICES, default=list(MODEL_CHOICES),
                   help="models to compare (default all three)")
    p.add_argument("--no-train", action="store_true", help="only load finished runs; fail if one is missing")
    p.add_argument("--limit", type=int, help="evaluate the first N samples of each split only")
    p.add_argument("--no-progress", action="store_true", help="no progress bars or per-epoch lines")
    _add_schedule_options(p)
    p.set_defaults(func=_cmd_compare)

    # predict
    p = sub.add_parser("predict", help="predict meshes for images (PLY/OBJ/GLB + overlay PNG)",
                       description="Any common image file and size; RGBA, greyscale and non-square images are "
                                   "converted with a notice.")
    p.add_argument("images", nargs="+", type=Path, metavar="IMAGE", help="image files")
    p.add_argument("-o", "--out", type=Path, required=True, help="output directory")
    p.add_argument("--checkpoint", type=Path, default=Path("runs/cpu/emlp"),
                   help="checkpoint file or run directory (default runs/cpu/emlp, the demo's EMLP)")
    p.add_argument("--formats", nargs="+", default=["ply", "obj", "glb"], choices=("ply", "obj", "glb"),
                   help="mesh formats to write (default all three)")
    p.add_argument("--no-overlay", action="store_true", help="do not write the overlay PNG")
    p.add_argument("--device", help="torch device: cpu, cuda or cuda:N (default cuda when present, else cpu)")
    p.add_argument("--batch-size", type=int, default=8, help="images per forward pass (default 8)")
    p.add_argument("--hand", choices=("auto", "right", "left"), default="auto",
                   help="which hand the images show: auto (default) lets a small classifier tell from each image "
                        "(the side and its confidence are printed and written to the joints JSON); left hands are "
                        "predicted as mirrored right hands and mirrored back")
    p.add_argument("--max-pixels", type=int, default=None,
                   help="refuse images with more pixels than this (default 64 megapixels, e.g. 8000x8000)")
    p.add_argument("--force", action="store_true",
                   help="write into -o even where it holds files eqhand predict did not write (they are kept "
                        "unless a prediction has the same name)")
    p.add_argument("--allow-nonfinite", action="store_true",
                   help="predict on images with NaN / infinite pixels (replaced, with a notice) or with one value "
                        "in every pixel; by default they are refused")
    p.set_defaults(func=_cmd_predict)

    # params (eqhand.apps.parameters)
    p = sub.add_parser("params", help="the parameter table per component, model and preset (Table 3); "
                                      "`eqhand params --help` lists its options", add_help=False)
    p.add_argument("rest", nargs=argparse.REMAINDER, help="arguments for the parameter table (see eqhand params --help)")
    p.set_defaults(func=_cmd_params)
    return parser


def _at_least(value: int | None, low: int, option: str) -> None:
    if value is not None and value < low:
        raise UsageError(f"{option} {value}: out of range", expected=f"an integer >= {low}",
                         fix=f"e.g. {option} {max(low, 1)}" + (" or leave it out for all" if option == "--limit" else ""))


def _train_config(args: argparse.Namespace) -> Any:
    """The TrainConfig from the preset and the options; its refusals (UsageError: an out-of-range
    value; TypeError: a ``--set`` value of the wrong type compared with a number) are named here as
    the training settings'."""
    overrides = _overrides(args)
    try:
        return get_preset(args.preset, args.model, **overrides).validate()
    except (UsageError, TypeError) as exc:
        raise UsageError(f"invalid training settings: {exc}", fix="correct the option or --set value") from None


def _cmd_train(args: argparse.Namespace) -> int:
    from eqhand.distributed import init_from_env, shutdown
    from eqhand.train import train

    cfg = _train_config(args)
    out = args.out or Path("runs") / args.preset / args.model
    ctx = init_from_env()
    try:  # rank 0 holds OUT for the whole run: a second writer is refused, a refusal leaves no folder
        with hold_folder(out, option="--out") if ctx.is_main else contextlib.nullcontext():
            res = train(cfg, out_dir=out, data=args.data, resume=args.resume, overwrite=args.overwrite,
                        progress=not args.no_progress, ctx=ctx, train_split=args.split, init_checkpoint=args.init)
    finally:
        shutdown(ctx)
    if res.history:
        last = res.history[-1]
        print(f"eqhand train: {args.model} finished epoch {last['epoch']}: loss {last['loss']:.4g}; "
              f"checkpoints in {out}")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from eqhand.checkpoint import describe_checkpoint, load_checkpoint
    from eqhand.evaluate import SPLITS, evaluate_splits, format_results, summarise, write_json
    from eqhand.inference import load_predictor

    _at_least(args.limit, 1, "--limit")
    _at_least(args.batch_size, 1, "--batch-size")
    ck = load_checkpoint(args.checkpoint)
    print(describe_checkpoint(ck), flush=True)  # which file and epoch, before the (slow) model build
    p = load_predictor(ck)  # the model, the mesh and the regressor saved with the model (versioned by the topology hash)
    ck = p.checkpoint
    res = evaluate_splits(p.model, args.data, splits=args.splits or SPLITS, image_size=p.image_size,
                          batch_size=args.batch_size, neighbours=p.mesh.neighbours, limit=args.limit,
                          joint_regressor=p.regressor)
    s = summarise(res, "mpvpe" if all("mpvpe" in r for r in res.values()) else "mpjpe")
    if args.json:  # the file first: printing to the terminal never costs the results
        write_json({"checkpoint": ck["path"], "epoch": ck["epoch"], "model_config": ck["model_config"],
                    "results": res, "summary": s}, args.json)
    print(format_results(res))
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from eqhand.apps.compare import compare

    _at_least(args.limit, 1, "--limit")
    res = compare(args.preset, data=args.data, out=args.out, runs_dir=args.runs, models=args.models,
                  train_missing=not args.no_train, overrides=_overrides(args), progress=not args.no_progress,
                  eval_limit=args.limit)
    print(Path(res["paths"]["markdown"]).read_text())
    print("written: " + ", ".join(str(p) for p in res["paths"].values()))
    return 0


def _cmd_predict(args: argparse.Namespace) -> int:
    from eqhand.distributed import parse_device
    from eqhand.apps.predict import predict_files

    _at_least(args.batch_size, 1, "--batch-size")
    _at_least(args.max_pixels, 1, "--max-pixels")
    device = parse_device(args.device) if args.device else None
    with hold_folder(args.out, option="-o"):  # one writer; a refused predict leaves no folder or record
        predict_files(args.checkpoint, args.images, args.out, formats=args.formats, with_overlay=not args.no_overlay,
                      device=device, max_pixels=args.max_pixels, batch_size=args.batch_size, force=args.force,
                      hand=args.hand, allow_nonfinite=args.allow_nonfinite)
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    rc = parameters.main(list(args.rest))
    return int(rc or 0)


_INTERRUPT_HINTS = {
    "train": "nothing is lost: the same command with --resume continues from the last completed epoch",
    "synth": "nothing is lost: rerun the same command to resume (finished samples are kept)",
}


def _interrupt_hint(args: argparse.Namespace) -> str:
    key = getattr(args, "data_command", None) or getattr(args, "command", None)
    return _INTERRUPT_HINTS.get(key or "", "outputs are written atomically, so no file is left half-written")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 bug, 2 user error, 130 interrupted)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ascii_fallback()  # a terminal that cannot show '°' gets ' deg', never a crash after the work
    debug = bool(os.environ.get("EQHAND_DEBUG"))
    while argv[:1] == ["--debug"]:
        debug, argv = True, argv[1:]
    if argv[:1] == ["params"]:  # forwarded whole: argparse's REMAINDER drops leading options
        args = argparse.Namespace(func=_cmd_params, rest=argv[1:], command="params")
    else:
        args = build_parser().parse_args(argv)
    _quiet_known_warnings()
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"eqhand: interrupted; {_interrupt_hint(args)}", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the boundary: every exception ends in one line and a status
        return report_error("eqhand", exc, debug or getattr(args, "debug", False))


def _quiet_known_warnings() -> None:
    """Warnings eqhand knows are harmless for what it does, silenced before escnn is imported.

    escnn 1.0.11 (escnn/group/groups/so3group.py) warns on import that py3nj is missing and that it
    will compute SO(3) Clebsch-Gordan coefficients numerically. eqhand asks escnn only for C8
    steerable convolutions (rot2dOnR2(8)); its SO(2)/SO(3) stages are EMLP's, so those coefficients
    are never computed and the two lines are noise on every command. Only that message is matched;
    every other warning is still shown.
    """
    import warnings

    warnings.filterwarnings("ignore", message=r"`py3nj` package not found", category=UserWarning)


if __name__ == "__main__":
    sys.exit(main())
