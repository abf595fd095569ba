r"""Evaluation on the fixed-orientation and the rotated validation sets.

The rotated protocol: the same validation hands with image and mesh rotated together about the
camera axis. On disk (``eqhand data synth``) the splits are

* ``val``: the fixed-orientation set (the training orientation range),
* ``val_rot90``, ``val_rot180``, ``val_rot270``: the paper's rotated set (Table 2's "rotated" column
  is the mean over these three),
* ``val_rot45``: all multiples of 45 degrees (the odd ones need interpolation on the pixel grid, so
  even an exactly C8-equivariant model is only approximately equivariant on them).

When a rotated split is not on disk, :class:`Rotated90` builds it in memory from ``val`` for
multiples of 90 degrees, exactly: ``image -> rot90(image, k)``, ``vertices -> vertices @ Rz(-k 90deg)^T``
(docs/CONVENTIONS.md; this needs the principal point at the image centre, as the synthetic data
and the re-centred real crops have).

For an exactly equivariant model ``f``: ``MPVPE(f(rot x), v Rz^T) == MPVPE(f(x), v)``, so its rotated
error equals its fixed error up to rounding; a model that is not equivariant has no such tie.
"""

from __future__ import annotations

import importlib
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader, Dataset, Subset

from eqhand.checkpoint import atomic_write_text
from eqhand.losses import laplacian_loss, laplacian_matrix, vertex_loss
from eqhand.metrics import MetricAccumulator

__all__ = [
    "SPLITS",
    "ROTATED_SPLITS",
    "FIXED_SPLIT",
    "Rotated90",
    "rz_camera",
    "resize_images",
    "collate",
    "open_split",
    "available_splits",
    "predict",
    "evaluate_model",
    "evaluate_splits",
    "summarise",
    "write_json",
]

FIXED_SPLIT = "val"
ROTATED_SPLITS = ("val_rot90", "val_rot180", "val_rot270")
SPLITS = (FIXED_SPLIT, *ROTATED_SPLITS, "val_rot45")


def rz_camera(theta_deg: float, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """``Rz(-theta)``: the camera-frame rotation matching a CCW image rotation by ``theta`` (exact at 90k)."""
    k = theta_deg / 90.0
    if abs(k - round(k)) < 1e-12:
        c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][int(round(k)) % 4]
    else:
        c, s = math.cos(math.radians(theta_deg)), math.sin(math.radians(theta_deg))
    # Rz(-theta) = [[cos, sin, 0], [-sin, cos, 0], [0, 0, 1]]
    return torch.tensor([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]], dtype=dtype)


class Rotated90(Dataset):
    """``base`` with every sample rotated by ``k * 90`` degrees CCW about the camera axis (exact).

    Rotates ``image`` (and ``mask``) with ``torch.rot90(., k, dims=(-2, -1))`` and the point sets
    ``vertices``, ``vertices_cam``, ``joints3d``, ``root`` by ``Rz(-k 90deg)``; ``rotation_deg`` grows by
    ``90 k``. Other keys are passed through (2D joints are dropped: they would need the image size).
    """

    POINT_KEYS = ("vertices", "vertices_cam", "joints3d", "root")

    def __init__(self, base: Dataset, k: int) -> None:
        self.base = base
        self.k = int(k) % 4
        self._rz = rz_camera(90.0 * self.k)

    def __len__(self) -> int:
        return len(self.base)  # type: ignore[arg-type]

    def __getitem__(self, i: int) -> dict[str, Any]:
        s = dict(self.base[i])
        for key in ("image", "mask"):
            if key in s:
                s[key] = torch.rot90(torch.as_tensor(s[key]), self.k, dims=(-2, -1))
        for key in self.POINT_KEYS:
            if key in s:
                v = torch.as_tensor(s[key])
                s[key] = v @ self._rz.to(v.dtype).T
        s.pop("joints2d", None)
        if "rotation_deg" in s:
            s["rotation_deg"] = float(s["rotation_deg"]) + 90.0 * self.k
        return s


# ---------------------------------------------------------------------------------------------
# batches

def resize_images(images: torch.Tensor, size: int) -> torch.Tensor:
    """Resize ``(B, 3, H, W)`` to ``(B, 3, size, size)``.

    When ``H`` is a multiple of ``size`` this is exact area averaging (``avg_pool2d`` with kernel
    ``H / size``), which commutes with 90-degree rotations; otherwise antialiased bilinear.
    """
    if images.ndim != 4 or images.shape[-1] != images.shape[-2]:
        raise ValueError(f"resize_images: expected square images (B, 3, H, H), got {tuple(images.shape)}")
    h = images.shape[-1]
    if h == size:
        return images
    if h > size and h % size == 0:
        return F.avg_pool2d(images, kernel_size=h // size)
    return F.interpolate(images, size=(size, size), mode="bilinear", align_corners=False, antialias=h > size)


def collate(samples: Sequence[Mapping[str, Any]]) -> dict[str, torch.Tensor]:
    """Stack the keys training and evaluation need: ``image (B,3,H,W)``, ``vertices (B,954,3)``, ``index``."""
    try:
        images = torch.stack([torch.as_tensor(s["image"], dtype=torch.float32) for s in samples])
        verts = torch.stack([torch.as_tensor(s["vertices"], dtype=torch.float32) for s in samples])
    except KeyError as exc:
        raise KeyError(f"a dataset sample has no {exc} key; samples must be dicts with 'image' (3,H,W) and "
                       f"'vertices' (954,3) (docs/CONVENTIONS.md)") from None
    except RuntimeError as exc:
        raise ValueError(f"samples of one batch have different shapes ({exc}); all images must be the same "
                         f"size (3, H, H) and all meshes (954, 3)") from None
    out = {"image": images, "vertices": verts}
    if all("index" in s for s in samples):
        out["index"] = torch.as_tensor([int(s["index"]) for s in samples])
    for key in ("rotation_deg", "extra_rotation_deg"):
        if all(key in s for s in samples):
            out[key] = torch.as_tensor([float(s[key]) for s in samples], dtype=torch.float64)
    return out


# ---------------------------------------------------------------------------------------------
# data on disk (engineer B's loader)

def _dataset_module() -> Any:
    try:
        return importlib.import_module("eqhand.data.dataset")
    except ImportError as exc:
        raise RuntimeError(f"eqhand.data.dataset is not importable ({exc}); it provides the on-disk loader") from exc


#: Cached synthetic splits opened in this process (path, split, size, manifest time) -> dataset: the
#: models of one comparison share decoded samples instead of decoding every PNG again.
_OPENED: dict[tuple, Dataset] = {}


def _is_real_world(root: Path) -> bool:
    return (root / "params.mat").is_file()


def open_split(data_dir: str | os.PathLike, split: str, cache: bool = True, size: int | None = None) -> Dataset:
    """The dataset of ``split`` under ``data_dir``.

    ``size``: the image size wanted; when it divides the stored size the loader block-averages
    exactly (and caches the small images), otherwise the images come at their stored size (and
    :func:`resize_images` resizes each batch).

    * A synthetic dataset (``eqhand data synth``): the split folder ``data_dir/split``
      (``cache=True`` keeps decoded samples in memory after their first read, and the dataset
      object is reused by later calls in the same process while the split's manifest is unchanged).
    * The real-world dataset of Ge et al. (a folder with ``params.mat``): ``train`` and ``val`` are
      the 500 / 83 split of :class:`eqhand.data.realworld.RealWorldDataset`, with re-centred crops
      (principal point at the image centre) so that rotations about the camera axis are exact
      image rotations; the rotated 90-degree splits are built from ``val``; ``val_rot45`` is absent.

    A missing rotated 90-degree split is built in memory from ``val`` (:class:`Rotated90`).
    """
    root = Path(data_dir)
    if not root.is_dir():
        raise FileNotFoundError(f"data directory {root} does not exist; create it with "
                                f"`eqhand data synth --out {root}`")
    if _is_real_world(root) and split in ("train", FIXED_SPLIT):
        from eqhand.data.realworld import RealWorldDataset

        try:
            return RealWorldDataset(root, indices=split, recentre=True, size=size)
        except ValueError:
            return RealWorldDataset(root, indices=split, recentre=True)
    if (root / split).is_dir() and not _is_real_world(root):
        manifest = root / split / "manifest.json"
        key = (str(root.resolve()), split, size, manifest.stat().st_mtime_ns if manifest.is_file() else None)
        if cache and key in _OPENED:
            return _OPENED[key]
        mod = _dataset_module()
        try:
            ds = mod.SynthDataset(root / split, cache=cache, size=size)
        except ValueError as exc:  # eqhand.data.errors.DataError: size does not divide the stored size
            if size is None or "must divide" not in str(exc):
                raise
            ds = mod.SynthDataset(root / split, cache=cache)
        if cache:
            _OPENED[key] = ds
        return ds
    if split in ROTATED_SPLITS and (_is_real_world(root) or (root / FIXED_SPLIT).is_dir()):
        k = {"val_rot90": 1, "val_rot180": 2, "val_rot270": 3}[split]
        return Rotated90(open_split(root, FIXED_SPLIT, cache=cache, size=size), k)
    present = sorted(p.name for p in root.iterdir() if p.is_dir())
    raise FileNotFoundError(f"split {split!r} not found under {root} (found {present}); regenerate it with "
                            f"`eqhand data synth --out {root}`")


def available_splits(data_dir: str | os.PathLike, wanted: Iterable[str] = SPLITS) -> list[str]:
    """The splits of ``wanted`` that :func:`open_split` can open under ``data_dir``."""
    root = Path(data_dir)
    if _is_real_world(root):
        return [s for s in wanted if s in ("train", FIXED_SPLIT, *ROTATED_SPLITS)]
    out = []
    for s in wanted:
        if (root / s).is_dir() or (s in ROTATED_SPLITS and (root / FIXED_SPLIT).is_dir()):
            out.append(s)
    return out


# ---------------------------------------------------------------------------------------------
# evaluation

def _model_device(model: torch.nn.Module) -> torch.device:
    for p in model.parameters():
        return p.device
    for b in model.buffers():
        return b.device
    return torch.device("cpu")


@torch.no_grad()
def predict(model: torch.nn.Module, dataset: Dataset, *, image_size: int | None = None, batch_size: int = 32,
            limit: int | None = None) -> tuple[torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
    """Run ``model`` (in eval mode) over ``dataset``: ``(pred, target, extras)`` with meshes ``(n, 954, 3)``.

    ``extras`` holds ``index``, ``rotation_deg`` and ``extra_rotation_deg`` when the samples have them.
    """
    if limit is not None:
        dataset = Subset(dataset, range(min(limit, len(dataset))))  # type: ignore[arg-type]
    if len(dataset) == 0:  # type: ignore[arg-type]
        raise ValueError("predict: the dataset is empty")
    was_training = model.training
    model.eval()
    device = _model_device(model)
    preds, targets, extras = [], [], {}
    try:
        loader = DataLoader(dataset, batch_size=batch_size, shuffle=False, collate_fn=collate,
                            generator=torch.Generator().manual_seed(0))  # leaves the global RNG alone
        for batch in loader:
            images = batch["image"].to(device)
            if image_size is not None:
                images = resize_images(images, image_size)
            preds.append(model(images).float().cpu())
            targets.append(batch["vertices"])
            for k in ("index", "rotation_deg", "extra_rotation_deg"):
                if k in batch:
                    extras.setdefault(k, []).append(batch[k])
    finally:
        model.train(was_training)
    return torch.cat(preds), torch.cat(targets), {k: torch.cat(v) for k, v in extras.items()}


def evaluate_model(model: torch.nn.Module, dataset: Dataset, *, image_size: int | None = None,
                   batch_size: int = 32, neighbours: object | None = None, limit: int | None = None,
                   per_angle: bool = False) -> dict[str, Any]:
    """Metrics of ``model`` on ``dataset``: mpvpe, pa_mpvpe, f@5mm, f@15mm (means) and count.

    With ``neighbours`` also the losses ``vertex`` (Eq. 1) and ``laplacian`` (Eq. 2) in mm^2. With
    ``per_angle`` the metrics are also broken down by the rotation the split applied to each sample
    (``extra_rotation_deg`` when the samples carry it, as in ``val_rot45``, else ``rotation_deg``;
    rounded to 1 degree).
    """
    pred, target, extras = predict(model, dataset, image_size=image_size, batch_size=batch_size, limit=limit)
    acc = MetricAccumulator()
    acc.update(pred, target)
    out: dict[str, Any] = acc.summary()
    if neighbours is not None:
        lap = laplacian_matrix(neighbours, pred.shape[1], dtype=torch.float64)
        out["vertex"] = float(vertex_loss(pred.double(), target.double()))
        out["laplacian"] = float(laplacian_loss(pred.double(), target.double(), lap))
    key = "extra_rotation_deg" if "extra_rotation_deg" in extras else "rotation_deg"
    if per_angle and key in extras:
        per = acc.per_sample()
        angles = torch.round(extras[key]) % 360
        out["per_angle"] = {
            f"{int(a)}": {k: float(v[angles == a].mean()) for k, v in per.items()} | {"count": int((angles == a).sum())}
            for a in torch.unique(angles).tolist()
        }
    return out


def evaluate_splits(model: torch.nn.Module, data: str | os.PathLike | Mapping[str, Dataset], *,
                    splits: Iterable[str] = SPLITS, image_size: int | None = None, batch_size: int = 32,
                    neighbours: object | None = None, limit: int | None = None,
                    progress: bool = False) -> dict[str, dict[str, Any]]:
    """:func:`evaluate_model` on each split: ``{split: metrics}`` (splits that are absent are skipped)."""
    if isinstance(data, Mapping):
        sets = {s: data[s] for s in splits if s in data}
    else:
        sets = {s: open_split(data, s, size=image_size) for s in available_splits(data, splits)}
    if not sets:
        raise FileNotFoundError(f"none of the splits {list(splits)} is available in {data}")
    results = {}
    for name, ds in sets.items():
        if progress:
            print(f"  evaluating {name} ({len(ds)} samples)", flush=True)  # type: ignore[arg-type]
        results[name] = evaluate_model(model, ds, image_size=image_size, batch_size=batch_size,
                                       neighbours=neighbours, limit=limit, per_angle=name == "val_rot45")
    return results


def summarise(results: Mapping[str, Mapping[str, Any]], metric: str = "mpvpe") -> dict[str, float | None]:
    """Table 2's two columns from :func:`evaluate_splits`' output.

    ``fixed`` = ``metric`` on ``val``; ``rotated`` = the sample-weighted mean over val_rot90/180/270
    (the paper's protocol); ``rot45`` = ``metric`` on ``val_rot45``; ``ratio`` = rotated / fixed.
    """
    def get(split: str) -> float | None:
        r = results.get(split)
        return None if r is None else float(r[metric])

    rot = [(results[s][metric], results[s]["count"]) for s in ROTATED_SPLITS if s in results]
    rotated = sum(v * n for v, n in rot) / sum(n for _, n in rot) if rot else None
    fixed = get(FIXED_SPLIT)
    return {"fixed": fixed, "rotated": rotated, "rot45": get("val_rot45"),
            "ratio": (rotated / fixed) if (rotated is not None and fixed) else None}


def write_json(obj: Any, path: str | os.PathLike) -> Path:
    """Write ``obj`` as indented JSON atomically (temp file + ``os.replace``)."""
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")
