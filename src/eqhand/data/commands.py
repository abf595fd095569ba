"""The ``eqhand data ...`` subcommands: ``synth``, ``grid`` and ``check``.

``register(subparsers)`` adds ``data`` (with its three subcommands) to the main CLI's argparse
subparsers; ``main(argv)`` runs them directly (``python -m eqhand.data.commands synth ...``).

Examples::

    eqhand data synth --out data/synth --n-train 500 --n-val 83 --seed 0 [--size 256]
                      [--train-rotation 30] [--workers N] [--clean]
    eqhand data grid --data data/synth/val --out reports/sample_grid.png
    eqhand data check --data data/synth
    eqhand data check --real-world data/real_world_testset [--mesh-dir DIR]

Exit status: 0 ok, 2 for bad arguments or data (``check``: problems found, one ``problem:`` line
each on stderr), 1 only for a bug, 130 when interrupted (rerunning ``synth`` resumes).
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def _add_synth(sub) -> None:
    p = sub.add_parser("synth", help="generate the synthetic datasets (train, val and rotated val sets)",
                       description="Write train, val, val_rot90/180/270 and val_rot45 to --out "
                                   "(PNG + NPZ per sample, JSON manifests; resumable, deterministic).")
    p.add_argument("--out", default="data/synth", help="output folder (default: data/synth)")
    p.add_argument("--n-train", type=int, default=500, help="training hands (default: 500, the paper's split)")
    p.add_argument("--n-val", type=int, default=83, help="validation hands (default: 83, the paper's split)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--size", type=int, default=256, help="image size in pixels (default: 256)")
    p.add_argument("--world", choices=("default", "realcrops"), default="default",
                   help="synthetic world (docs/DATA.md): default, or realcrops (real-crop cameras, forearms and "
                        "sleeves, cluttered backgrounds, left hands, blur/noise/JPEG)")
    p.add_argument("--train-rotation", type=float, default=30.0,
                   help="in-plane rotation range +-DEG of train and val (default: 30)")
    p.add_argument("--supersample", type=int, default=1, help="anti-aliasing sub-pixels per axis (default: 1)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: number of CPUs)")
    p.add_argument("--clean", action="store_true",
                   help="delete the files of an existing dataset in --out (only those it lists) and start over")
    p.add_argument("--force", action="store_true",
                   help="with --clean: go ahead although --out holds files the generator did not write (they are kept)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(_run=_run_synth, func=run)


def _add_grid(sub) -> None:
    p = sub.add_parser("grid", help="picture of 16 samples with the mesh overlaid (PNG)")
    p.add_argument("--data", default="data/synth/val", help="a split folder or a real-world dataset folder")
    p.add_argument("--out", default="reports/sample_grid.png", help="output PNG (default: reports/sample_grid.png)")
    p.add_argument("--n", type=int, default=16, help="number of samples (default: 16)")
    p.add_argument("--tile", type=int, default=256, help="tile size in pixels (default: 256)")
    p.add_argument("--recentre", action="store_true", help="real-world data: re-centred crops")
    p.set_defaults(_run=_run_grid, func=run)


def _add_check(sub) -> None:
    p = sub.add_parser("check", help="verify a synthetic dataset (hashes, manifests, exact rotations) or load a real one")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--data", default=None, help="synthetic dataset root (default: data/synth)")
    g.add_argument("--real-world", default=None, help="Ge et al. 2019 real-world dataset folder")
    p.add_argument("--mesh-dir", default=None, help="real-world meshes folder (default: <real-world>/real_hand_3D_mesh)")
    p.add_argument("--no-rotations", action="store_true", help="skip the exact-rotation comparison")
    p.set_defaults(_run=_run_check, func=run)


def _run_synth(args) -> int:
    from ..errors import UsageError
    from .errors import DataError
    from .storage import generate_dataset
    from .synthetic import SynthConfig

    try:  # the options' values are checked by SynthConfig (UsageError): named here as the synth options
        config = SynthConfig.named(args.world, size=args.size, rotation_range_deg=args.train_rotation,
                                   supersample=args.supersample)
    except UsageError as exc:
        raise DataError(f"invalid synth option: {exc}", fix="see `eqhand data synth --help`") from None
    t0 = time.perf_counter()
    meta = generate_dataset(args.out, n_train=args.n_train, n_val=args.n_val, seed=args.seed, config=config,
                            workers=args.workers, progress=not args.no_progress, clean=args.clean,
                            force=args.force)
    dt = time.perf_counter() - t0
    n = sum(v["n"] for v in meta["splits"].values())
    print(f"wrote {args.out}: {args.n_train} train + {args.n_val} val hands ({n} samples over "
          f"{len(meta['splits'])} splits) at {args.size}x{args.size} in {dt:.1f} s")
    return 0


def _run_grid(args) -> int:
    from .dataset import open_dataset
    from .grid import make_grid

    kwargs = {"recentre": True} if args.recentre else {}
    ds = open_dataset(args.data, **kwargs)
    out = make_grid(ds, args.out, n=args.n, tile=args.tile)
    print(f"wrote {out} ({min(args.n, len(ds))} samples of {args.data})")
    return 0


def _run_check(args) -> int:
    if args.real_world:
        from .realworld import RealWorldDataset

        ds = RealWorldDataset(args.real_world, mesh_dir=args.mesh_dir)
        left = sum(bool(ds.record(k)["is_left"]) for k in range(len(ds)))
        if not ds.has_meshes:  # the layout as the public repository ships it
            print(f"ok: {args.real_world}: {len(ds)} samples, joints only (no {ds.mesh_dir.name}/: mesh metrics "
                  f"and mesh losses are off; joints in mm), {left} left hands")
            return 0
        print(f"ok: {args.real_world}: {len(ds)} samples, {ds.faces.shape[0]} faces, 954 vertices each")
        return 0
    from .verification import verify_dataset

    root = args.data or "data/synth"
    problems, summary = verify_dataset(root, check_rotations=not args.no_rotations)
    print(json.dumps(summary, indent=2))
    if problems:
        for p in problems[:50]:
            print("problem:", p, file=sys.stderr)
        print(f"{len(problems)} problem(s) in {root}", file=sys.stderr)
        return 2  # damaged data is the user's to fix (exit 1 is reserved for bugs)
    print(f"ok: {root}")
    return 0


def _add_subcommands(sub) -> None:
    _add_synth(sub)
    _add_grid(sub)
    _add_check(sub)


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``data {synth, grid, check}`` to an argparse subparsers object; returns the ``data`` parser.

    The parsed arguments carry ``func`` (:func:`run`): ``args.func(args)`` executes the chosen
    subcommand and returns its exit status (2 with a one-line message for a DataError).
    """
    p = subparsers.add_parser("data", help="synthetic data, sample grid and dataset checks")
    sub = p.add_subparsers(dest="data_command", metavar="{synth,grid,check}")
    sub.required = True
    _add_subcommands(sub)
    return p


def run(args) -> int:
    """Execute parsed arguments from :func:`register` or :func:`main`'s parser.

    Errors propagate to the caller's error boundary (``eqhand.apps.cli.main`` or :func:`main`).
    """
    return int(args._run(args) or 0)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m eqhand.data.commands", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="data_command", metavar="{synth,grid,check}")
    sub.required = True
    _add_subcommands(sub)
    return parser


def main(argv=None) -> int:
    """Run ``synth``, ``grid`` or ``check`` (as ``eqhand data`` would)."""
    from ..errors import report_error

    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except KeyboardInterrupt:
        print("interrupted; rerun the same command to resume", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the error boundary of this entry point
        return report_error("eqhand data", exc, debug=False)


if __name__ == "__main__":
    sys.exit(main())
