"""The on-disk format of the synthetic datasets: PNG + NPZ per sample, JSON manifests.

Layout of ``eqhand data synth --out DIR``::

    DIR/run.json                 identity of the run (seed, sizes, config, generator version);
                                 written first, used to resume
    DIR/dataset.json             the root manifest, written last: seed, generator version,
                                 topology hash, config, splits and their sizes
    DIR/<split>/manifest.json    the split manifest, written when the split is complete:
                                 one entry per sample (stem, hand index, extra rotation, SHA-256
                                 of both files)
    DIR/<split>/<stem>.png       RGB uint8 image
    DIR/<split>/<stem>.npz       mask, vertices, vertices_cam, joints3d, joints2d, K, root,
                                 rotation_deg, extra_rotation_deg, index, png_sha256

Splits: ``train``, ``val``, ``val_rot90``, ``val_rot180``, ``val_rot270``, ``val_rot45``
(:data:`eqhand.data.synthetic.VAL_SPLITS`); stems are ``00000``, ``00001``, ... (in ``val_rot45``
stem ``8 i + k`` is hand ``i`` turned by ``45 k`` degrees).

**Atomic and resumable.** Every file is written to a temporary name in its folder and moved into
place with ``os.replace``. A sample is written PNG first, NPZ second, and the NPZ records the PNG's
SHA-256: a sample counts as present only when its NPZ loads and that hash matches the PNG. The
loaders read only samples listed in a split manifest, and a manifest exists only once its split is
complete, so an interrupted run leaves nothing a loader would take. Rerunning the same command
resumes (present samples are kept, the rest regenerated; the generator is deterministic, so the
result is byte-identical to an uninterrupted run); ``clean=True`` starts over. One writer at a
time: the run holds ``DIR`` (:mod:`eqhand.folder_lock`), so a second run, or a ``--clean``, while
the first is alive is refused before it deletes or writes anything.

**Deterministic bytes.** PNG (Pillow, no metadata) and NPZ (a zip with fixed timestamps) bytes
depend only on the arrays; the manifests hold no times or paths. The same seed and settings give
the same bytes, whatever the number of workers.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..folder_lock import LOCK_NAME, hold_folder
from ..hand import template
from .errors import DataError, DataFileError, IncompleteDatasetError
from .parallel import ordered_bounded, progress_bar, spawn_pool
from .files import ManifestWriter, atomic_write_bytes, atomic_write_json, file_sha256, npz_bytes, png_bytes, sha256
from .synthetic import GENERATOR_VERSION, VAL_SPLITS, SynthConfig, generate_sample, generate_val_family

FORMAT = "eqhand-synth/1"
SPLITS = ("train",) + VAL_SPLITS
NPZ_KEYS = ("mask", "vertices", "vertices_cam", "joints3d", "joints2d", "K", "root", "rotation_deg",
            "extra_rotation_deg", "index", "png_sha256")


# ---------------------------------------------------------------------- samples
def write_sample(folder: Path, stem: str, record: dict) -> dict:
    """Write one record as ``stem.png`` then ``stem.npz``; returns its manifest entry."""
    png = png_bytes(record["image"])
    png_hash = sha256(png)
    arrays = {k: record[k] for k in NPZ_KEYS if k != "png_sha256"}
    arrays["rotation_deg"] = np.float64(record["rotation_deg"])
    arrays["extra_rotation_deg"] = np.float64(record["extra_rotation_deg"])
    arrays["index"] = np.int64(record["index"])
    arrays["png_sha256"] = np.array(png_hash)
    npz = npz_bytes(arrays)
    atomic_write_bytes(folder / f"{stem}.png", png)
    atomic_write_bytes(folder / f"{stem}.npz", npz)
    return _entry(stem, record, png_hash, sha256(npz))


def _entry(stem: str, record: dict, png_hash: str, npz_hash: str) -> dict:
    return {"stem": stem, "index": int(record["index"]), "extra_rotation_deg": float(record["extra_rotation_deg"]),
            "png_sha256": png_hash, "npz_sha256": npz_hash}


def existing_entry(folder: Path, stem: str) -> dict | None:
    """The manifest entry of a complete sample on disk, or None if it is missing or partial."""
    npz_path, png_path = folder / f"{stem}.npz", folder / f"{stem}.png"
    if not (npz_path.is_file() and png_path.is_file()):
        return None
    try:
        npz_raw = npz_path.read_bytes()
        with np.load(io.BytesIO(npz_raw), allow_pickle=False) as z:
            png_hash = str(z["png_sha256"])
            record = {"index": int(z["index"]), "extra_rotation_deg": float(z["extra_rotation_deg"])}
    except Exception:
        return None
    if file_sha256(png_path) != png_hash:
        return None
    return _entry(stem, record, png_hash, sha256(npz_raw))


def read_sample(folder: str | os.PathLike, stem: str, entry: dict | None = None) -> dict:
    """Read a sample's record (numpy arrays; ``image (H, W, 3) uint8``). Raises DataFileError.

    ``entry``: the sample's manifest entry; both files' SHA-256 must then match it, so a damaged
    (or replaced) file is refused, never decoded into different pixels or meshes.
    """
    from PIL import Image

    folder = Path(folder)
    png_path, npz_path = folder / f"{stem}.png", folder / f"{stem}.npz"
    png, npz = _read_checked(png_path, entry, "png_sha256"), _read_checked(npz_path, entry, "npz_sha256")
    try:
        with Image.open(io.BytesIO(png)) as im:
            image = np.asarray(im.convert("RGB"))
    except Exception as exc:
        raise DataFileError(png_path, f"is not a readable PNG ({exc}); rerun `eqhand data synth` to repair") from None
    try:
        with np.load(io.BytesIO(npz), allow_pickle=False) as z:
            rec = {k: z[k] for k in NPZ_KEYS}
    except Exception as exc:
        raise DataFileError(npz_path, f"is not a readable NPZ with keys {NPZ_KEYS} ({exc})") from None
    rec["image"] = image
    rec["rotation_deg"] = float(rec["rotation_deg"])
    rec["extra_rotation_deg"] = float(rec["extra_rotation_deg"])
    rec["index"] = int(rec["index"])
    rec["png_sha256"] = str(rec["png_sha256"])
    return rec


def _read_checked(path: Path, entry: dict | None, key: str) -> bytes:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise DataFileError(path, "is missing; rerun `eqhand data synth` with the same arguments to repair") from None
    except IsADirectoryError:
        raise DataFileError(path, "is a folder, expected a sample file; rerun `eqhand data synth` with --clean") from None
    if entry is not None and sha256(data) != entry.get(key):
        raise DataFileError(path, "is damaged: its SHA-256 differs from the one its split's manifest.json records "
                                  "(the file or the manifest changed after they were written); `eqhand data check` "
                                  "lists every such file; rerun `eqhand data synth` with the same arguments to repair")
    return data


# ---------------------------------------------------------------------- manifests
def read_split_manifest(folder: str | os.PathLike) -> dict:
    """The manifest of a split folder; raises if the split is missing or incomplete."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DataFileError(folder, "is not a folder; expected a split folder such as data/synth/val "
                                    "(create it with `eqhand data synth --out data/synth`)")
    path = folder / "manifest.json"
    if not path.is_file():
        if (folder / "dataset.json").is_file() or (folder / "run.json").is_file():
            raise DataFileError(folder, "is a dataset root, not a split: pass one of its split folders, e.g. "
                                        f"{folder / 'val'}")
        raise IncompleteDatasetError(
            f"{folder} has no manifest.json: the split is incomplete (an interrupted run?) or not an "
            "eqhand dataset; rerun `eqhand data synth` with the same arguments to resume"
        )
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DataFileError(path, f"is not valid JSON ({exc}); rerun `eqhand data synth` with --clean to rewrite it") from None
    check_split_manifest(manifest, path)
    return manifest


_ENTRY_TYPES = {"stem": str, "index": int, "extra_rotation_deg": (int, float), "png_sha256": str, "npz_sha256": str}
_STEM = re.compile(r"[0-9]{1,12}")


def check_split_manifest(manifest, path: str | os.PathLike) -> None:
    """Raise :class:`DataFileError` unless ``manifest`` has the split manifest's structure: format,
    ``n``, ``size``, ``split`` and a ``samples`` list of entries with a numeric ``stem`` (never a
    path), an ``index`` and both SHA-256 hashes."""
    fix = "the manifest is damaged: rerun `eqhand data synth` with the same arguments and --clean"
    if not isinstance(manifest, dict):
        raise DataFileError(path, f"holds a JSON {type(manifest).__name__}, expected an object; {fix}")
    if manifest.get("format") != FORMAT:
        raise DataFileError(path, f"has format {manifest.get('format')!r}, expected {FORMAT!r}")
    for key, kind in (("n", int), ("size", int), ("split", str), ("samples", list)):
        if not isinstance(manifest.get(key), kind) or isinstance(manifest.get(key), bool):
            found = "no such key" if key not in manifest else f"{type(manifest[key]).__name__} {manifest[key]!r:.40}"
            raise DataFileError(path, f"key {key!r}: expected a {kind.__name__}, found {found}; {fix}")
    for i, e in enumerate(manifest["samples"]):
        if not isinstance(e, dict):
            raise DataFileError(path, f"samples[{i}] is a {type(e).__name__}, expected an object; {fix}")
        for key, kind in _ENTRY_TYPES.items():
            if key not in e or not isinstance(e[key], kind) or isinstance(e[key], bool):
                found = "it is missing" if key not in e else f"found {e[key]!r:.40}"
                raise DataFileError(path, f"samples[{i}] key {key!r}: expected a {getattr(kind, '__name__', 'number')}, "
                                          f"{found}; {fix}")
        if not _STEM.fullmatch(e["stem"]):
            raise DataFileError(path, f"samples[{i}] stem {e['stem']!r:.40} is not a sample number like '00012'; {fix}")
    if manifest["n"] != len(manifest["samples"]):
        raise DataFileError(path, f"says n={manifest['n']} but lists {len(manifest['samples'])} samples; {fix}")


@dataclass(frozen=True)
class RunSpec:
    """What identifies a generation run (two runs with equal specs write the same bytes)."""

    seed: int
    n_train: int
    n_val: int
    config: SynthConfig

    def to_dict(self) -> dict:
        return {"format": FORMAT, "generator_version": GENERATOR_VERSION, "seed": self.seed,
                "n_train": self.n_train, "n_val": self.n_val, "config": self.config.to_dict(),
                "topology_hash": template(self.config.n_vertices).topology_hash()}

    def split_sizes(self) -> dict[str, int]:
        return {"train": self.n_train, "val": self.n_val, "val_rot90": self.n_val, "val_rot180": self.n_val,
                "val_rot270": self.n_val, "val_rot45": 8 * self.n_val}


def _stems(split: str, index: int) -> list[str]:
    if split == "val_rot45":
        return [f"{8 * index + k:05d}" for k in range(8)]
    return [f"{index:05d}"]


# ---------------------------------------------------------------------- generation
def _task(args) -> list[tuple[str, dict]]:
    out, spec_dict, kind, index = args
    out = Path(out)
    seed = spec_dict["seed"]
    config = SynthConfig.from_dict(spec_dict["config"])
    splits = ("train",) if kind == "train" else VAL_SPLITS
    present = _present(out, splits, index)
    if present is not None:
        return present
    if kind == "train":
        families = {"train": [generate_sample(seed, index, config, "train")]}
    else:
        families = generate_val_family(seed, index, config)
    entries = []
    for split in splits:
        for stem, rec in zip(_stems(split, index), families[split]):
            entries.append((split, write_sample(out / split, stem, rec)))
    return entries


def _present(out: Path, splits, index: int) -> list[tuple[str, dict]] | None:
    """Entries of all samples of one hand if every one of them is complete on disk, else None."""
    entries = []
    for split in splits:
        for stem in _stems(split, index):
            e = existing_entry(out / split, stem)
            if e is None:
                return None
            entries.append((split, e))
    return entries


_TEMPORARY = re.compile(r"\.([0-9]+\.(png|npz)|manifest\.json|run\.json|dataset\.json)\.(.+\.tmp|tmp-[0-9]+)")


def _temporaries(out: Path) -> set[Path]:
    """Temporary files of the generator's interrupted writes (``.NAME.*.tmp``, and ``.NAME.tmp-PID`` of
    older versions, for its own NAMEs only: a user's hidden file is never taken for one)."""
    return {p for p in out.rglob(".*tmp*") if p.is_file() and _TEMPORARY.fullmatch(p.name)}


def _cleanup_temporaries(out: Path) -> int:
    stale = _temporaries(out)
    for p in stale:
        p.unlink(missing_ok=True)
    return len(stale)


def owned_files(out: Path, spec_dict: dict | None) -> set[Path]:
    """Every path the generator writes under ``out`` for the run ``spec_dict`` (run.json's content):
    the manifests, and each split's sample files ``stem.png`` / ``stem.npz`` for the stems its size
    implies. Without a readable run.json only the manifests and the samples they list count."""
    files = {out / "run.json", out / "dataset.json"}
    for split in SPLITS:
        files.add(out / split / "manifest.json")
    sizes: dict[str, int] = {}
    if isinstance(spec_dict, dict):
        try:
            spec = RunSpec(int(spec_dict["seed"]), int(spec_dict["n_train"]), int(spec_dict["n_val"]), SynthConfig())
            sizes = spec.split_sizes()
        except (KeyError, TypeError, ValueError):
            sizes = {}
    for split in SPLITS:
        stems: set[str] = set()
        if split in sizes:
            n_hands = sizes[split] // 8 if split == "val_rot45" else sizes[split]
            stems.update(st for i in range(n_hands) for st in _stems(split, i))
        try:
            stems.update(str(e["stem"]) for e in read_split_manifest(out / split)["samples"])
        except DataError:
            pass
        files.update(out / split / f"{st}.{ext}" for st in stems for ext in ("png", "npz"))
    return files


def _read_json_or_none(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _clean(out: Path, force: bool) -> None:
    """Delete the files this generator wrote in ``out`` (:func:`owned_files`), and the folders that end
    up empty; refuse (unless ``force``) when ``out`` holds anything else, which is then kept."""
    owned = owned_files(out, _read_json_or_none(out / "run.json"))
    temporaries = _temporaries(out)
    split_dirs = {out / s for s in SPLITS}
    foreign = sorted(p for p in out.rglob("*") if p not in owned and p not in temporaries and p not in split_dirs
                     and p != out / LOCK_NAME and not (p.is_dir() and any(q.is_relative_to(p) for q in split_dirs)))
    if foreign and not force:
        shown = ", ".join(str(p.relative_to(out)) for p in foreign[:5]) + (" ..." if len(foreign) > 5 else "")
        raise DataError(f"--clean refused: {out} holds {len(foreign)} file(s) the generator did not write ({shown})",
                        fix="move them out, choose another --out, or add --force to delete only the dataset's "
                            "own files and keep them")
    for p in sorted(owned | temporaries):
        if p.is_file() or p.is_symlink():
            p.unlink()
    for d in sorted(split_dirs, reverse=True):
        if d.is_dir() and not any(d.iterdir()):
            d.rmdir()


def _prepare(out: Path, spec: RunSpec, clean: bool, force: bool = False) -> None:
    run_path = out / "run.json"
    if out.exists() and not out.is_dir():
        raise DataError(f"--out {out} is a file", expected="a folder for the dataset (new or empty)",
                        fix="choose another --out")
    is_dataset = run_path.is_file() or (out / "dataset.json").is_file()
    cleaned = False
    if out.exists() and clean:
        if any(out.iterdir()) and not is_dataset:
            raise DataError(f"--clean refused: {out} is not empty and is not an eqhand dataset "
                            "(no run.json / dataset.json); choose another --out")
        _clean(out, force)
        cleaned = True  # what is left is the user's, kept with their consent (--force)
    if run_path.is_file():
        previous = _read_json_or_none(run_path)
        if previous != spec.to_dict():
            diff = sorted(k for k in spec.to_dict() if not isinstance(previous, dict) or previous.get(k) != spec.to_dict()[k])
            raise DataError(
                f"{out} holds a dataset generated with different settings (differs in: {', '.join(diff)}); "
                "rerun with --clean to regenerate it, or use another --out"
            )
    elif not cleaned and out.exists() and any(p for p in out.iterdir() if not p.name.startswith(".")):
        raise DataError(f"{out} is not empty and is not an eqhand dataset; choose an empty --out or pass --clean")
    out.mkdir(parents=True, exist_ok=True)
    for split in SPLITS:
        (out / split).mkdir(exist_ok=True)
    _cleanup_temporaries(out)
    if not run_path.is_file():
        atomic_write_json(run_path, spec.to_dict())


def task_stream(out: Path, spec_dict: dict, n_train: int, n_val: int) -> Iterator[tuple]:
    """The generation tasks, lazily, hand by hand: ``(out, spec, "train" | "val", index)``; the more
    expensive validation hands interleaved with training hands for load balance. Memory O(1) in n."""
    for i in range(max(n_train, n_val)):
        if i < n_train:
            yield (str(out), spec_dict, "train", i)
        if i < n_val:
            yield (str(out), spec_dict, "val", i)


def generate_dataset(out: str | os.PathLike, n_train: int = 500, n_val: int = 83, seed: int = 0,
                     config: SynthConfig | None = None, workers: int | None = None, progress: bool = True,
                     clean: bool = False, force: bool = False) -> dict:
    """Write (or resume) a synthetic dataset; returns the root manifest plus ``elapsed_s``.

    ``workers``: processes (default: the number of CPUs; 1 runs in this process). ``clean``: delete
    the files of the dataset already in ``out`` first (refused if ``out`` holds other files, unless
    ``force``, which keeps them). Tasks are streamed and manifests written entry by entry, so memory
    does not grow with ``n_train`` / ``n_val``.
    """
    config = config or SynthConfig()
    if n_train < 0 or n_val < 0:
        raise DataError(f"n_train and n_val must be >= 0, got {n_train}, {n_val}",
                        fix="pass --n-train / --n-val of 0 or more")
    spec = RunSpec(int(seed), int(n_train), int(n_val), config)
    with hold_folder(out, option="--out"):  # one writer: a second synth (or --clean) is refused, not interleaved
        return _generate(Path(out), spec, workers, progress, clean, force)


def _close_all(writers, keep: bool) -> None:
    """Close every manifest writer, even when one fails (a full disk): the rest are dropped then, so
    no temporary file stays behind; the first failure is raised. Dropping (``keep`` false: another
    error is on its way) raises nothing, so that error is the one reported."""
    error = None
    for w in writers:
        try:
            w.close(keep=keep and error is None)
        except Exception as exc:  # noqa: BLE001 - re-raised below, after the others are closed
            error = error or exc
    if error is not None and keep:
        raise error


def _generate(out: Path, spec: RunSpec, workers: int | None, progress: bool, clean: bool, force: bool) -> dict:
    config = spec.config
    n_train, n_val = spec.n_train, spec.n_val
    t0 = time.perf_counter()
    _prepare(out, spec, clean, force)
    spec_dict = spec.to_dict()
    sizes = spec.split_sizes()
    topo = spec_dict["topology_hash"]
    writers = {split: ManifestWriter(out / split / "manifest.json", {
        "format": FORMAT, "split": split, "n": sizes[split], "seed": spec.seed, "generator_version": GENERATOR_VERSION,
        "topology_hash": topo, "size": config.size, "n_vertices": config.n_vertices}) for split in SPLITS}
    workers = max(1, int(workers if workers is not None else (os.cpu_count() or 1)))
    total = n_train + n_val
    bar = progress_bar(total, progress, desc="eqhand data synth", unit="hand")
    complete = False
    try:
        tasks = task_stream(out, spec_dict, n_train, n_val)
        if workers == 1 or total <= 1:
            results = map(_task, tasks)
            pool = contextlib.nullcontext()
        else:
            pool = spawn_pool(workers)
            results = ordered_bounded(pool, _task, tasks, window=4 * workers)
        with pool:
            for entries in results:
                for split, e in entries:
                    writers[split].add(e)
                bar.update(1)
        for split in SPLITS:
            if writers[split].n != sizes[split]:
                raise DataError(f"split {split}: expected {sizes[split]} samples, generated {writers[split].n}")
        complete = True
    finally:
        bar.close()
        _close_all(writers.values(), complete)
    root = dict(spec_dict)
    root["splits"] = {s: {"n": sizes[s], "dir": s} for s in SPLITS}
    atomic_write_json(out / "dataset.json", root)
    root = dict(root)
    root["elapsed_s"] = time.perf_counter() - t0
    return root
