"""``eqhand data check``: is a synthetic dataset on disk what its manifests say?

``verify_dataset(root) -> (problems, summary)``: an empty ``problems`` list means every file
listed exists with its recorded SHA-256, the manifests agree, and the rotated validation splits are
the exact turns of ``val``. Damage (a missing key, a mistyped entry, a corrupt file) is reported as
a problem, never a crash; a ``root`` that is not a dataset folder at all raises :class:`DataError`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..hand import template
from .errors import DataError
from .storage import FORMAT, file_sha256, read_sample, read_split_manifest
from .synthetic import GENERATOR_VERSION, rotate_record

__all__ = ["verify_dataset", "check_dataset_root"]


def check_dataset_root(root: str | os.PathLike, command: str = "train") -> Path:
    """``root`` as a Path if it can be a dataset folder; else a :class:`DataError` naming what it is."""
    root = Path(root)
    if not root.exists():
        raise DataError(f"{command}: the dataset folder {root} does not exist",
                        fix=f"create it with `eqhand data synth --out {root}` or pass another path")
    if not root.is_dir():
        raise DataError(f"{command}: {root} is a file", expected="a dataset folder (with dataset.json and train/, val/)",
                        fix="pass the folder `eqhand data synth --out` wrote")
    if (root / "manifest.json").is_file() and not (root / "dataset.json").is_file():
        raise DataError(f"{command}: {root} is one split of a dataset, not the dataset folder",
                        fix=f"pass its parent: {root.parent}")
    return root


def _root_manifest_problem(meta) -> str | None:
    if not isinstance(meta, dict):
        return f"holds a JSON {type(meta).__name__}, expected an object"
    splits = meta.get("splits")
    if not isinstance(splits, dict):
        return "key 'splits': expected an object of split -> {dir, n}, found " + ("nothing" if splits is None else repr(splits)[:40])
    if not isinstance(meta.get("config", {}), dict):
        return "key 'config': expected an object"
    for name, info in splits.items():
        if not isinstance(info, dict):
            return f"split {name!r}: expected an object with 'dir' and 'n', found {info!r:.40}"
        d, n = info.get("dir"), info.get("n")
        if not isinstance(d, str) or not d or "/" in d or "\\" in d or d in (".", ".."):
            return f"split {name!r}: 'dir' is {d!r}, expected the split's folder name (e.g. {name!r})"
        if not isinstance(n, int) or isinstance(n, bool) or n < 0:
            return f"split {name!r}: 'n' is {n!r}, expected a sample count"
    return None


def _run_record_problems(root: Path, meta: dict) -> list[str]:
    """``dataset.json`` repeats ``run.json`` (the run's identity) and adds the splits: where the two
    disagree, one of them changed after it was written."""
    run_path = root / "run.json"
    try:
        run = json.loads(run_path.read_text())
    except FileNotFoundError:
        return []  # a dataset from before run.json existed
    except (OSError, ValueError) as exc:
        return [f"{run_path} is not valid JSON ({exc}); it is damaged: rerun `eqhand data synth` with the same "
                f"arguments and --clean"]
    if not isinstance(run, dict):
        return [f"{run_path} holds a JSON {type(run).__name__}, expected an object; it is damaged"]
    differ = sorted(k for k in set(run) | (set(meta) - {"splits"}) if run.get(k) != meta.get(k))
    if not differ:
        return []
    return [f"{root / 'dataset.json'} and {run_path} disagree on {', '.join(differ)}: one of them is damaged; rerun "
            f"`eqhand data synth` with the same arguments to rewrite dataset.json (or with --clean to start over)"]


def verify_dataset(root: str | os.PathLike, check_rotations: bool = True) -> tuple[list[str], dict]:
    """Check a dataset written by :func:`generate_dataset`; returns ``(problems, summary)``.

    Checks: the root and split manifests exist and agree (format, seed, generator version, sizes),
    every listed file exists with the recorded SHA-256, the topology hash matches the current
    template, and (``check_rotations``) ``val_rot90/180/270`` and the even entries of ``val_rot45``
    are the exact turns of ``val`` (pixels, mask and every coordinate array).
    """
    root = Path(root)
    problems: list[str] = []
    summary: dict = {"root": str(root), "splits": {}}
    path = root / "dataset.json"
    check_dataset_root(root, command="data check")
    if not path.is_file():
        return [f"{path} is missing: the run did not finish (rerun `eqhand data synth` to resume)"], summary
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        return [f"{path} is not valid JSON ({exc})"], summary
    shape = _root_manifest_problem(meta)
    if shape:
        return [f"{path}: {shape}; the root manifest is damaged: rerun `eqhand data synth` with the same "
                f"arguments to rewrite it"], summary
    if meta.get("format") != FORMAT:
        problems.append(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
    problems.extend(_run_record_problems(root, meta))
    if meta.get("generator_version") != GENERATOR_VERSION:
        problems.append(f"{path}: generator version {meta.get('generator_version')} differs from this "
                        f"code's {GENERATOR_VERSION}: regenerate with --clean for identical bytes")
    n_vertices = meta.get("config", {}).get("n_vertices", 954)
    if not isinstance(n_vertices, int) or isinstance(n_vertices, bool) or n_vertices <= 0:
        return problems + [f"{path}: config.n_vertices is {n_vertices!r}, expected a positive integer"], summary
    try:
        topo = template(n_vertices).topology_hash()
    except ValueError as exc:
        return problems + [f"{path}: config.n_vertices={n_vertices}: no mesh template of that size ({exc})"], summary
    if meta.get("topology_hash") != topo:
        problems.append(f"{path}: topology hash {meta.get('topology_hash')} != current template's {topo}")
    summary.update({k: meta.get(k) for k in ("seed", "generator_version", "topology_hash")})
    for split, info in meta.get("splits", {}).items():
        folder = root / info["dir"]
        try:
            m = read_split_manifest(folder)
        except DataError as exc:
            problems.append(str(exc))
            continue
        if m["n"] != info["n"] or len(m["samples"]) != info["n"]:
            problems.append(f"{folder / 'manifest.json'}: {len(m['samples'])} samples, expected {info['n']}")
        if m.get("seed") != meta.get("seed") or m.get("topology_hash") != meta.get("topology_hash"):
            problems.append(f"{folder / 'manifest.json'}: seed/topology hash disagree with {path}")
        bad = 0
        for e in m["samples"]:
            for ext, key in (("png", "png_sha256"), ("npz", "npz_sha256")):
                f = folder / f"{e['stem']}.{ext}"
                if not f.is_file():
                    problems.append(f"{f} is missing")
                    bad += 1
                elif file_sha256(f) != e[key]:
                    problems.append(f"{f}: SHA-256 differs from the manifest (modified or corrupt)")
                    bad += 1
        summary["splits"][split] = {"n": len(m["samples"]), "bad_files": bad}
    rotated = [s for s in ("val_rot90", "val_rot180", "val_rot270", "val_rot45") if s in summary["splits"]]
    if check_rotations and "val" in summary["splits"] and len(rotated) == 4:
        val = read_split_manifest(root / "val")["samples"]
        pairs = [(f"val_rot{90 * k}", k, lambda i: f"{i:05d}") for k in (1, 2, 3)]
        pairs += [("val_rot45", k // 2, (lambda kk: (lambda i: f"{8 * i + kk:05d}"))(k)) for k in (0, 2, 4, 6)]
        mismatches = 0
        for e in val:
            try:
                base = read_sample(root / "val", e["stem"])
            except DataError as exc:
                problems.append(str(exc))
                continue
            for split, k, stem_of in pairs:
                try:
                    other = read_sample(root / split, stem_of(e["index"]))
                except DataError as exc:
                    problems.append(str(exc))
                    continue
                expect = rotate_record(base, k)
                for key in ("image", "mask", "vertices", "vertices_cam", "joints3d", "root"):
                    if not np.array_equal(expect[key], other[key]):
                        problems.append(f"{root / split / stem_of(e['index'])}: {key} is not the exact "
                                        f"{90 * k}-degree turn of val/{e['stem']}")
                        mismatches += 1
        summary["rotation_pairs_checked"] = len(val) * len(pairs)
        summary["rotation_mismatches"] = mismatches
    return problems, summary
