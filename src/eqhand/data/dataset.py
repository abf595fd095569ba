"""torch Datasets for the synthetic data (on disk or in memory) and a DataLoader helper.

Every dataset yields the sample dict of :mod:`eqhand.data.samples` (docs/CONVENTIONS.md), block
averaged exactly to ``size`` when asked (a divisor of the stored size).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import torch
from torch.utils.data import DataLoader, Dataset

from .errors import DataError, DataFileError
from .realworld import RealWorldDataset
from .resize import block_factor
from .samples import SAMPLE_KEYS, downsample_record, record_to_sample
from .storage import read_sample, read_split_manifest
from .synthetic import SynthConfig, generate_sample

__all__ = ["SAMPLE_KEYS", "SynthDataset", "HandMeshDataset", "InMemoryDataset", "downsample_record",
           "record_to_sample", "synthetic_sample", "make_synthetic", "make_loader", "open_dataset"]

class SynthDataset(Dataset):
    """A split folder written by ``eqhand data synth`` (e.g. ``data/synth/val``).

    ``size``: optional output size (a divisor of the stored size). ``cache``: keep decoded samples
    in memory after the first read (about 0.8 MB per 256 px sample). Only samples listed in the
    split manifest are read, so an interrupted run is never half-loaded (the constructor raises
    :class:`~eqhand.data.errors.IncompleteDatasetError` instead).
    """

    def __init__(self, folder: str | os.PathLike, size: int | None = None, cache: bool = False):
        self.folder = Path(folder)
        self.cache = bool(cache)
        self._cache: dict[int, dict] = {}
        self.manifest = read_split_manifest(self.folder)
        self.entries = self.manifest["samples"]
        stored = int(self.manifest["size"])
        if size is not None:
            block_factor(stored, size, f"the stored image size of {self.folder}")
        self.size = int(size) if size is not None else stored
        self.split = self.manifest["split"]

    def __len__(self) -> int:
        return len(self.entries)

    def metadata(self, i: int) -> dict:
        """Manifest entry of sample ``i``: stem, hand index, extra rotation, file hashes."""
        return dict(self.entries[i])

    def record(self, i: int) -> dict:
        """The stored numpy record of sample ``i`` (full size)."""
        if not -len(self) <= i < len(self):
            raise IndexError(f"sample {i} out of range for {len(self)} samples in {self.folder}")
        return read_sample(self.folder, self.entries[i]["stem"], self.entries[i])  # hashes checked

    def __getitem__(self, i: int) -> dict:
        if self.cache and i in self._cache:
            return {k: (v.clone() if isinstance(v, torch.Tensor) else v) for k, v in self._cache[i].items()}
        sample = record_to_sample(self.record(i), None if self.size == int(self.manifest["size"]) else self.size)
        if self.cache:
            self._cache[i] = {k: (v.clone() if isinstance(v, torch.Tensor) else v) for k, v in sample.items()}
        return sample


HandMeshDataset = SynthDataset
"""Alias used by :mod:`eqhand.evaluate` (``HandMeshDataset(data_dir / split)``)."""


class InMemoryDataset(Dataset):
    """Samples held in memory (a list of numpy records, e.g. from :func:`make_synthetic`)."""

    def __init__(self, records: Sequence[dict], size: int | None = None):
        self.records = list(records)
        self.size = size
        self._cache: dict[int, dict] = {}

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, i: int) -> dict:
        if not -len(self) <= i < len(self):
            raise IndexError(f"sample {i} out of range for {len(self)} in-memory samples")
        i = i % len(self)
        if i not in self._cache:
            self._cache[i] = record_to_sample(self.records[i], self.size)
        return {k: (v.clone() if isinstance(v, torch.Tensor) else v) for k, v in self._cache[i].items()}


def synthetic_sample(seed: int, index: int, config: SynthConfig | None = None, split: str = "train",
                     extra_rotation_deg: float = 0.0) -> dict:
    """One rendered synthetic sample as the torch sample dict (image ``(3, H, W)`` float32 in [0, 1])."""
    return record_to_sample(generate_sample(seed, index, config, split, extra_rotation_deg))


def make_synthetic(n: int, size: int = 64, seed: int = 0, rotation: float | tuple[float, float] = 30.0,
                   extra_rotation_deg: float = 0.0, split: str = "train", render_size: int | None = None,
                   config: SynthConfig | None = None) -> InMemoryDataset:
    """An in-memory synthetic dataset of ``n`` hands (for tests and quick experiments).

    ``rotation``: the in-plane range, ``r`` for ``U(-r, r)`` (0 gives upright hands);
    ``extra_rotation_deg``: an exact extra turn of every sample (e.g. 90 for the rotated copies
    of the same hands: same ``seed``/``split``/``rotation`` give the same hands);
    ``render_size``: render at this size and block-average down to ``size`` (default: render at
    ``size`` directly). Identical arguments give identical tensors.
    """
    if isinstance(rotation, tuple):
        lo, hi = rotation
        if lo != -hi:
            raise DataError(f"rotation range must be symmetric (-r, r), got {rotation}")
        rotation = float(hi)
    base = config or SynthConfig()
    cfg = SynthConfig(**{**base.__dict__, "size": int(render_size or size), "rotation_range_deg": float(rotation)})
    records = [generate_sample(seed, i, cfg, split, extra_rotation_deg) for i in range(int(n))]
    return InMemoryDataset(records, size=None if render_size is None else size)


def make_loader(dataset: Dataset, batch_size: int = 8, shuffle: bool = False, seed: int = 0,
                num_workers: int = 0, drop_last: bool = False) -> DataLoader:
    """A DataLoader with a seeded shuffle (the same ``seed`` gives the same batches)."""
    gen = torch.Generator()
    gen.manual_seed(int(seed))
    return DataLoader(dataset, batch_size=batch_size, shuffle=shuffle, generator=gen, num_workers=num_workers,
                      drop_last=drop_last)


def open_dataset(path: str | os.PathLike, size: int | None = None, **kwargs) -> Dataset:
    """Open a synthetic split folder or a real-world dataset folder (auto-detected)."""
    p = Path(path)
    if (p / "manifest.json").is_file():
        return SynthDataset(p, size=size)
    if (p / "params.mat").is_file() or (p / "images").is_dir():
        return RealWorldDataset(p, size=size, **kwargs)
    if (p / "dataset.json").is_file():
        raise DataFileError(p, "is a synthetic dataset root: open one of its splits, e.g. "
                               f"{p / 'train'} or {p / 'val_rot90'}")
    return SynthDataset(p, size=size)  # raises the right error
