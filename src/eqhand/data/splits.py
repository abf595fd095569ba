"""The named splits of a dataset folder: ``train``, ``val`` and the rotated validation sets.

On disk (``eqhand data synth``) the splits are

* ``val``: the fixed-orientation set (the training orientation range),
* ``val_rot90``, ``val_rot180``, ``val_rot270``: the paper's rotated set (Table 2's "rotated" column
  is the mean over these three),
* ``val_rot45``: all multiples of 45 degrees (the odd ones need interpolation on the pixel grid, so
  even an exactly C8-equivariant model is only approximately equivariant on them).

When a rotated 90-degree split is not on disk, :func:`open_split` builds it in memory from ``val``
with :class:`eqhand.data.rotated.Rotated90`, exactly: ``open_split(d, "val_rotK")[i]`` is the
``i``-th ``val`` sample turned by ``K`` degrees.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from torch.utils.data import Dataset

from .dataset import SynthDataset
from .realworld import RealWorldDataset
from .resize import SizeNotDivisible
from .rotated import Rotated90
from .rotated45 import Rotated45

__all__ = ["SPLITS", "ROTATED_SPLITS", "FIXED_SPLIT", "open_split", "available_splits"]

FIXED_SPLIT = "val"
ROTATED_SPLITS = ("val_rot90", "val_rot180", "val_rot270")
SPLITS = (FIXED_SPLIT, *ROTATED_SPLITS, "val_rot45")

#: Cached synthetic splits opened in this process (path, split, size, manifest time) -> dataset: the
#: models of one comparison share decoded samples instead of decoding every PNG again.
_OPENED: dict[tuple, Dataset] = {}


def _is_real_world(root: Path) -> bool:
    return (root / "params.mat").is_file()


def open_split(data_dir: str | os.PathLike, split: str, cache: bool = True, size: int | None = None) -> Dataset:
    """The dataset of ``split`` under ``data_dir``.

    ``size``: the image size wanted; when it divides the stored size the loader block-averages
    exactly (and caches the small images), otherwise the images come at their stored size (and
    :func:`eqhand.data.resize.resize_images` resizes each batch).

    * A synthetic dataset (``eqhand data synth``): the split folder ``data_dir/split``
      (``cache=True`` keeps decoded samples in memory after their first read, and the dataset
      object is reused by later calls in the same process while the split's manifest is unchanged).
    * The real-world dataset of Ge et al. (a folder with ``params.mat``): ``train`` and ``val`` are
      the 500 / 83 split of :class:`eqhand.data.realworld.RealWorldDataset`, with re-centred crops
      (principal point at the image centre) so that rotations about the camera axis are exact
      image rotations; the rotated 90-degree splits are built from ``val``, ``val_rot45`` too
      (:class:`eqhand.data.rotated45.Rotated45`: odd multiples of 45 degrees interpolated).

    A missing rotated 90-degree split is built in memory from ``val`` (:class:`Rotated90`).
    """
    root = Path(data_dir)
    if not root.is_dir():
        raise FileNotFoundError(f"data directory {root} does not exist; create it with "
                                f"`eqhand data synth --out {root}`")
    if _is_real_world(root) and split in ("train", FIXED_SPLIT):
        return RealWorldDataset(root, indices=split, recentre=True, size=size)
    if (root / split).is_dir() and not _is_real_world(root):
        manifest = root / split / "manifest.json"
        key = (str(root.resolve()), split, size, manifest.stat().st_mtime_ns if manifest.is_file() else None)
        if cache and key in _OPENED:
            return _OPENED[key]
        try:
            ds = SynthDataset(root / split, cache=cache, size=size)
        except SizeNotDivisible:  # read at the stored size; each batch is resized instead
            ds = SynthDataset(root / split, cache=cache)
        if cache:
            _OPENED[key] = ds
        return ds
    if split == "val_rot45" and _is_real_world(root):
        return Rotated45(open_split(root, FIXED_SPLIT, cache=cache, size=size))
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
        return [s for s in wanted if s in ("train", FIXED_SPLIT, *ROTATED_SPLITS, "val_rot45")]
    out = []
    for s in wanted:
        if (root / s).is_dir() or (s in ROTATED_SPLITS and (root / FIXED_SPLIT).is_dir()):
            out.append(s)
    return out
