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
result is byte-identical to an uninterrupted run); ``clean=True`` starts over.

**Deterministic bytes.** PNG (Pillow, no metadata) and NPZ (a zip with fixed timestamps) bytes
depend only on the arrays; the manifests hold no times or paths. The same seed and settings give
the same bytes, whatever the number of workers.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..hand import template
from .errors import DataError, DataFileError, IncompleteDatasetError
from .synthetic import GENERATOR_VERSION, VAL_SPLITS, SynthConfig, generate_sample, generate_val_family

FORMAT = "eqhand-synth/1"
SPLITS = ("train",) + VAL_SPLITS
NPZ_KEYS = ("mask", "vertices", "vertices_cam", "joints3d", "joints2d", "K", "root", "rotation_deg",
            "extra_rotation_deg", "index", "png_sha256")
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


# ---------------------------------------------------------------------- atomic files
def atomic_write_bytes(path: str | os.PathLike, data: bytes, durable: bool = False) -> None:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder + ``os.replace``).

    ``durable`` also fsyncs the file before the rename (used for the manifests). Samples skip it:
    an interrupted process cannot leave a partial file under the final name either way, and after
    a power loss the hash checks on resume catch a sample whose content did not reach the disk.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        if durable:
            fh.flush()
            os.fsync(fh.fileno())
    os.replace(tmp, path)


def atomic_write_json(path: str | os.PathLike, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode(), durable=True)


def png_bytes(image: np.ndarray) -> bytes:
    """PNG bytes of an ``(H, W, 3)`` uint8 image (deterministic: no metadata; fast zlib level 1)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image), mode="RGB").save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def npz_bytes(arrays: dict) -> bytes:
    """NPZ bytes with fixed zip timestamps (``numpy.savez_compressed`` stamps the current time)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=6) as zf:
        for key in sorted(arrays):
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            arr_buf = io.BytesIO()
            np.lib.format.write_array(arr_buf, np.asanyarray(arrays[key]), allow_pickle=False)
            zf.writestr(info, arr_buf.getvalue(), compress_type=zipfile.ZIP_DEFLATED, compresslevel=6)
    return buf.getvalue()


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: str | os.PathLike) -> str:
    return sha256(Path(path).read_bytes())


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


def read_sample(folder: str | os.PathLike, stem: str) -> dict:
    """Read a sample's record (numpy arrays; ``image (H, W, 3) uint8``). Raises DataFileError."""
    from PIL import Image

    folder = Path(folder)
    png_path, npz_path = folder / f"{stem}.png", folder / f"{stem}.npz"
    try:
        with Image.open(png_path) as im:
            image = np.asarray(im.convert("RGB"))
    except FileNotFoundError:
        raise DataFileError(png_path, "is missing; rerun `eqhand data synth` with the same arguments to repair") from None
    except Exception as exc:
        raise DataFileError(png_path, f"is not a readable PNG ({exc}); rerun `eqhand data synth` to repair") from None
    try:
        with np.load(npz_path, allow_pickle=False) as z:
            rec = {k: z[k] for k in NPZ_KEYS}
    except FileNotFoundError:
        raise DataFileError(npz_path, "is missing; rerun `eqhand data synth` with the same arguments to repair") from None
    except Exception as exc:
        raise DataFileError(npz_path, f"is not a readable NPZ with keys {NPZ_KEYS} ({exc})") from None
    rec["image"] = image
    rec["rotation_deg"] = float(rec["rotation_deg"])
    rec["extra_rotation_deg"] = float(rec["extra_rotation_deg"])
    rec["index"] = int(rec["index"])
    rec["png_sha256"] = str(rec["png_sha256"])
    return rec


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
    except Exception as exc:
        raise DataFileError(path, f"is not valid JSON ({exc})") from None
    if manifest.get("format") != FORMAT:
        raise DataFileError(path, f"has format {manifest.get('format')!r}, expected {FORMAT!r}")
    return manifest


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


def _cleanup_temporaries(out: Path) -> int:
    n = 0
    for p in out.rglob(".*.tmp-*"):
        p.unlink(missing_ok=True)
        n += 1
    return n


def _prepare(out: Path, spec: RunSpec, clean: bool) -> None:
    run_path = out / "run.json"
    if out.exists() and clean:
        if any(out.iterdir()) and not (run_path.is_file() or (out / "dataset.json").is_file()):
            raise DataError(f"--clean refused: {out} is not empty and is not an eqhand dataset "
                            "(no run.json / dataset.json); choose another --out")
        shutil.rmtree(out)
    if run_path.is_file():
        try:
            previous = json.loads(run_path.read_text())
        except Exception:
            previous = None
        if previous != spec.to_dict():
            diff = sorted(k for k in spec.to_dict() if previous is None or previous.get(k) != spec.to_dict()[k])
            raise DataError(
                f"{out} holds a dataset generated with different settings (differs in: {', '.join(diff)}); "
                "rerun with --clean to regenerate it, or use another --out"
            )
    elif out.exists() and any(p for p in out.iterdir() if not p.name.startswith(".")):
        raise DataError(f"{out} is not empty and is not an eqhand dataset; choose an empty --out or pass --clean")
    out.mkdir(parents=True, exist_ok=True)
    for split in SPLITS:
        (out / split).mkdir(exist_ok=True)
    _cleanup_temporaries(out)
    if not run_path.is_file():
        atomic_write_json(run_path, spec.to_dict())


def generate_dataset(out: str | os.PathLike, n_train: int = 500, n_val: int = 83, seed: int = 0,
                     config: SynthConfig | None = None, workers: int | None = None, progress: bool = True,
                     clean: bool = False) -> dict:
    """Write (or resume) a synthetic dataset; returns the root manifest plus ``elapsed_s``.

    ``workers``: processes (default: the number of CPUs; 1 runs in this process).
    """
    config = config or SynthConfig()
    if n_train < 0 or n_val < 0:
        raise ValueError(f"n_train and n_val must be >= 0, got {n_train}, {n_val}")
    spec = RunSpec(int(seed), int(n_train), int(n_val), config)
    out = Path(out)
    t0 = time.perf_counter()
    _prepare(out, spec, clean)
    spec_dict = spec.to_dict()
    tasks = [(str(out), spec_dict, "train", i) for i in range(n_train)]
    tasks += [(str(out), spec_dict, "val", i) for i in range(n_val)]
    # interleave the more expensive validation hands with training hands for load balance
    tasks.sort(key=lambda t: (t[3], t[2]))
    workers = max(1, int(workers if workers is not None else (os.cpu_count() or 1)))
    results: dict[str, dict[str, dict]] = {s: {} for s in SPLITS}
    bar = _progress(len(tasks), progress)
    try:
        if workers == 1 or len(tasks) <= 1:
            for t in tasks:
                for split, e in _task(t):
                    results[split][e["stem"]] = e
                bar.update(1)
        else:
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            saved = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
            try:
                for k in saved:
                    os.environ[k] = "1"
                pool = ctx.Pool(workers)
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
            with pool:
                for entries in pool.imap_unordered(_task, tasks, chunksize=2):
                    for split, e in entries:
                        results[split][e["stem"]] = e
                    bar.update(1)
    finally:
        bar.close()
    sizes = spec.split_sizes()
    topo = spec_dict["topology_hash"]
    for split in SPLITS:
        entries = [results[split][k] for k in sorted(results[split])]
        if len(entries) != sizes[split]:
            raise DataError(f"split {split}: expected {sizes[split]} samples, generated {len(entries)}")
        manifest = {"format": FORMAT, "split": split, "n": len(entries), "seed": spec.seed,
                    "generator_version": GENERATOR_VERSION, "topology_hash": topo, "size": config.size,
                    "n_vertices": config.n_vertices, "samples": entries}
        atomic_write_json(out / split / "manifest.json", manifest)
    root = dict(spec_dict)
    root["splits"] = {s: {"n": sizes[s], "dir": s} for s in SPLITS}
    atomic_write_json(out / "dataset.json", root)
    root = dict(root)
    root["elapsed_s"] = time.perf_counter() - t0
    return root


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(total: int, enabled: bool):
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    # disable=None: no bar when stderr is not a terminal (CI logs), one bar otherwise
    return tqdm(total=total, unit="hand", desc="eqhand data synth", disable=None, mininterval=0.5)


# ---------------------------------------------------------------------- verification
def verify_dataset(root: str | os.PathLike, check_rotations: bool = True) -> tuple[list[str], dict]:
    """Check a dataset written by :func:`generate_dataset`; returns ``(problems, summary)``.

    Checks: the root and split manifests exist and agree (format, seed, generator version, sizes),
    every listed file exists with the recorded SHA-256, the topology hash matches the current
    template, and (``check_rotations``) ``val_rot90/180/270`` and the even entries of ``val_rot45``
    are the exact turns of ``val`` (pixels, mask and every coordinate array).
    """
    from .synthetic import rotate_record

    root = Path(root)
    problems: list[str] = []
    summary: dict = {"root": str(root), "splits": {}}
    path = root / "dataset.json"
    if not path.is_file():
        if (root / "manifest.json").is_file():
            return [f"{root} is a split folder: pass the dataset root ({root.parent})"], summary
        return [f"{path} is missing: the run did not finish (rerun `eqhand data synth` to resume)"], summary
    try:
        meta = json.loads(path.read_text())
    except Exception as exc:
        return [f"{path} is not valid JSON ({exc})"], summary
    if meta.get("format") != FORMAT:
        problems.append(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
    if meta.get("generator_version") != GENERATOR_VERSION:
        problems.append(f"{path}: generator version {meta.get('generator_version')} differs from this "
                        f"code's {GENERATOR_VERSION}: regenerate with --clean for identical bytes")
    n_vertices = int(meta.get("config", {}).get("n_vertices", 954))
    topo = template(n_vertices).topology_hash()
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
