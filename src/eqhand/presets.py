"""Training schedules (training presets): the paper's schedule and a CPU schedule that trains in minutes.

A schedule says how a model is trained; the model's size is a separate name
(:mod:`eqhand.sizes`) that each schedule picks (``model_preset``). :data:`SCHEDULES` is the one
table of schedule names.

``paper`` (section 3.7): Adam, learning rate 1e-5 halved every 100 epochs, 1000 epochs, batch 8,
256x256 images, no data augmentation, ``L = L_v + 10 L_l`` from the first epoch, the model's
``paper`` size preset. Two options follow the authors' public code instead of the text:
``laplacian_from_epoch=50`` (MSE only for the first 50 epochs) and ``lr=1e-3``
(:data:`AUTHORS_CODE`).

``cpu``: the same loss, optimiser and model structure at the ``small`` size preset, on 64x64
images, batch 16, 40 epochs (learning rate halved after 25), learning rate 1e-2 for the EMLP and
1e-3 for the baselines, so that each model reaches a meaningful error in a few minutes on 2 CPU
cores. Measured (``make demo``, docs/TRAINING.md): mesh error fixed / rotated (90, 180, 270 deg)
EMLP 34.73 / 34.73 mm, MLP 33.12 / 116.78 mm, GNN 42.54 / 118.31 mm on the synthetic data;
training took about 260 s (EMLP), 104 s (MLP) and 127 s (GNN).
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from typing import Any

from eqhand.errors import UsageError
from eqhand.sizes import replace_fields, unknown_name

#: ``TrainConfig.precision``'s values (``eqhand train --precision``; :mod:`eqhand.precision`).
PRECISIONS = ("auto", "bf16", "fp32")

__all__ = ["TrainConfig", "PRECISIONS", "SCHEDULES", "SCHEDULE_NAMES", "AUTHORS_CODE", "REAL_PRETRAINING_DATA",
           "get_preset", "preset_names", "apply_overrides"]


@dataclass
class TrainConfig:
    """Everything that determines a training run (stored in every checkpoint as a JSON dict).

    **Arguments:**

    - ``model``: ``emlp``, ``mlp`` or ``gnn`` (``eqhand.registry.build_model``'s names).
    - ``model_preset``: the model's size (a name of :data:`eqhand.sizes.SIZES`); ``model_overrides`` its
      config fields. (Stored under this name in every checkpoint, so runs stay readable.)
    - ``epochs``, ``batch_size`` (global: split over DDP ranks), ``lr``, ``lr_step_epochs``,
      ``lr_gamma``: Adam with ``StepLR(step_size=lr_step_epochs, gamma=lr_gamma)`` stepped per epoch.
    - ``image_size``: square input size; data of another size is resized (exactly by area averaging
      when the sizes divide, which commutes with 90-degree rotations).
    - ``lambda_v``, ``lambda_l``: loss weights (1 and 10); ``laplacian_from_epoch``: epochs trained
      with ``lambda_l = 0`` first (0 = the paper's text, 50 = the authors' code).
    - ``loss_unit_mm``: coordinates are divided by this before the loss (1 = mm^2).
    - ``seed``; ``deterministic`` (``torch.use_deterministic_algorithms`` during training).
    - ``num_workers``: DataLoader workers (seeded from ``seed``, epoch and worker id).
    - ``max_steps``: stop after this many optimiser steps in total (smoke tests); ``None`` = no cap.
    - ``max_train_samples``: use only the first n training samples; ``None`` = all.
    - ``val_split``: the split evaluated after each ``val_every`` epochs to choose the best checkpoint.
    - ``weight_decay``, ``grad_clip`` (max global norm or ``None``).
    - ``precision``: ``fp32``, ``bf16`` (the forward pass under bfloat16 autocast; weights, Adam, the
      loss and evaluation in float32) or ``auto`` (bf16 where the CPU or GPU has it natively, else
      fp32): :mod:`eqhand.precision`. The checkpoint records what it resolved to; resume keeps that.
    - ``lr_schedule``: ``"step"`` (``StepLR``, above) or ``"cosine"``; ``warmup_epochs``: a linear
      warm-up of the learning rate over the first epochs (:mod:`eqhand.lr_schedule`).
    - ``augment``: training-time jitter strengths (:class:`eqhand.augment.Augment`'s fields, e.g.
      ``{"brightness": 0.2, "scale": 0.1}``); empty = none (the paper's section 3.7).
    - ``preset``: the name of the schedule these settings came from (a name of :data:`SCHEDULES`,
      or a free label such as ``"custom"``).
    """

    model: str = "emlp"
    model_preset: str = "small"
    model_overrides: dict[str, Any] = field(default_factory=dict)
    epochs: int = 1000
    batch_size: int = 8
    lr: float = 1e-5
    lr_step_epochs: int = 100
    lr_gamma: float = 0.5
    image_size: int = 256
    lambda_v: float = 1.0
    lambda_l: float = 10.0
    laplacian_from_epoch: int = 0
    loss_unit_mm: float = 1.0
    seed: int = 0
    deterministic: bool = True
    num_workers: int = 0
    max_steps: int | None = None
    max_train_samples: int | None = None
    val_split: str | None = "val"
    val_every: int = 1
    val_batch_size: int = 32
    weight_decay: float = 0.0
    grad_clip: float | None = None
    precision: str = "fp32"
    lr_schedule: str = "step"
    warmup_epochs: int = 0
    augment: dict[str, float] = field(default_factory=dict)
    preset: str = "custom"

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise UsageError(f"TrainConfig: unknown fields {unknown}; known fields are {sorted(names)}")
        return cls(**d)

    def validate(self) -> TrainConfig:
        def positive(name: str, allow_none: bool = False) -> None:
            v = getattr(self, name)
            if v is None and allow_none:
                return
            if v is None or v <= 0:
                raise UsageError(f"TrainConfig.{name} must be > 0, got {name}={v!r}")

        for n in ("epochs", "batch_size", "lr", "lr_step_epochs", "lr_gamma", "image_size", "loss_unit_mm",
                  "val_every", "val_batch_size"):
            positive(n)
        for n in ("max_steps", "max_train_samples", "grad_clip"):
            positive(n, allow_none=True)
        if self.precision not in PRECISIONS:
            raise UsageError(f"TrainConfig.precision: expected one of {', '.join(PRECISIONS)}, found {self.precision!r}",
                             fix="pass --precision auto, bf16 or fp32")
        from eqhand.augment import Augment
        from eqhand.lr_schedule import lr_factor

        Augment.from_dict(self.augment)
        lr_factor(0, schedule=self.lr_schedule, epochs=self.epochs, warmup_epochs=self.warmup_epochs)
        if self.laplacian_from_epoch < 0 or self.num_workers < 0 or self.lambda_v < 0 or self.lambda_l < 0:
            raise UsageError("TrainConfig: laplacian_from_epoch, num_workers, lambda_v and lambda_l must be >= 0, got "
                             f"{self.laplacian_from_epoch}, {self.num_workers}, {self.lambda_v}, {self.lambda_l}")
        return self


#: The two settings where the authors' public code differs from the paper's text.
AUTHORS_CODE: dict[str, Any] = {"laplacian_from_epoch": 50, "lr": 1e-3}

#: The training schedules: base settings per schedule, then per-model adjustments.
SCHEDULES: dict[str, dict[str, Any]] = {
    "paper": {
        "base": dict(model_preset="paper", epochs=1000, batch_size=8, lr=1e-5, lr_step_epochs=100,
                     lr_gamma=0.5, image_size=256, laplacian_from_epoch=0),
        "per_model": {},
    },
    "cpu": {
        "base": dict(model_preset="small", epochs=40, batch_size=16, lr=1e-3, lr_step_epochs=25,
                     lr_gamma=0.5, image_size=64, laplacian_from_epoch=0, val_every=5),
        # Learning rates chosen from short sweeps on the synthetic data (64 px): the EMLP sits on
        # a plateau (output near 0) for several epochs at 1e-3 and leaves it quickly at 1e-2; the
        # baselines did not improve on 1e-3 with 3e-3 or 3e-4. The EMLP's encoder downsamples by
        # 2x2 averages here, not the paper's max pools (issue 9, docs/TRAINING.md): trained the
        # same way, seeds 0 and 1, final fixed MPVPE 31.11 / 29.62 mm against 34.98 / 36.64 with
        # max pooling, all-45-degree 30.40 / 31.22 against 35.76 / 36.25, and a 45-degree
        # equivariance error that keeps falling with refinement (slope 2.4-2.6 against 1.2-1.3).
        "per_model": {"emlp": {"lr": 1e-2, "model_overrides": {"encoder_pooling": "average"}}},
    },
    # The real-photo protocol (issue 20, docs/TRAINING.md: every lever measured on the proxy): the
    # synthetic pre-training of `eqhand real` on REAL_PRETRAINING_DATA, then the fine-tuning on the
    # 500 joint-annotated photos. PROVISIONAL values while the levers are measured.
    "real-pretrain": {
        "base": dict(model_preset="small", epochs=12, batch_size=16, lr=1e-3, lr_schedule="cosine", warmup_epochs=1,
                     image_size=64, laplacian_from_epoch=0, val_split=None),
        "per_model": {"emlp": {"lr": 1e-2, "model_overrides": {"encoder_pooling": "average"}}},
    },
    "real": {
        "base": dict(model_preset="small", epochs=30, batch_size=16, lr=1e-3, lr_schedule="cosine", warmup_epochs=2,
                     image_size=64, laplacian_from_epoch=0, val_split=None,
                     augment={"brightness": 0.25, "contrast": 0.25, "saturation": 0.25, "colour": 0.08,
                              "noise": 0.02, "scale": 0.1, "translate": 0.08}),
        "per_model": {"emlp": {"lr": 3e-3, "model_overrides": {"encoder_pooling": "average"}}},
    },
}

#: The synthetic world the ``real-pretrain`` schedule trains on (``eqhand data synth`` settings).
REAL_PRETRAINING_DATA: dict[str, Any] = {"world": "realcrops", "seed": 0, "n_train": 1500, "n_val": 83, "size": 128}


SCHEDULE_NAMES: tuple[str, ...] = tuple(SCHEDULES)


def preset_names() -> list[str]:
    """The schedule names, sorted."""
    return sorted(SCHEDULES)


def get_preset(name: str, model: str = "emlp", **overrides: Any) -> TrainConfig:
    """The :class:`TrainConfig` of schedule ``name`` for ``model``, with ``overrides`` applied last."""
    if name not in SCHEDULES:
        raise unknown_name("training preset", name, preset_names(),
                           "a training preset is a schedule; model sizes (eqhand.sizes) are set with model_preset")
    p = copy.deepcopy(SCHEDULES[name])  # a config never shares a dict (model_overrides) with the table
    d: dict[str, Any] = {**p["base"], **p["per_model"].get(model, {}), "model": model, "preset": name}
    cfg = TrainConfig.from_dict(d)
    return apply_overrides(cfg, overrides)


def apply_overrides(cfg: TrainConfig, overrides: dict[str, Any]) -> TrainConfig:
    """A copy of ``cfg`` with ``overrides`` (field name -> value; ``None`` values are skipped).

    ``model_overrides`` merges into the schedule's (a user's ``{"vectors": 16}`` keeps the
    schedule's ``encoder_pooling``); give a key explicitly to change it."""
    overrides = {k: v for k, v in overrides.items() if v is not None}
    if isinstance(overrides.get("model_overrides"), dict):
        overrides["model_overrides"] = {**cfg.model_overrides, **overrides["model_overrides"]}
    new = replace_fields(cfg, overrides, what="training")
    return new.validate()
