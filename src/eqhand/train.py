r"""The training loop: Adam on ``lambda_v L_v + lambda_l L_l`` (Eq. 1 + Eq. 2) with a per-epoch schedule.

One epoch: the sampler's permutation (seeded with ``seed + epoch``) is cut into global batches of
``batch_size`` images ``(B, 3, H, W)`` and true meshes ``(B, 954, 3)`` (mm, root-relative); each
batch's images are resized to ``image_size``, the model predicts ``(B, 954, 3)``, the loss is
back-propagated and Adam steps; the learning rate is multiplied by ``lr_gamma`` every
``lr_step_epochs`` epochs (or warm-up + cosine: :mod:`eqhand.lr_schedule`). No data augmentation (the paper's
section 3.7) unless the config's ``augment`` asks for it (:mod:`eqhand.augment`: the ``real`` schedule's jitter,
drawn from a stream seeded by ``(seed, epoch)``, so resume stays exact).

After each epoch rank 0 appends a JSON line to ``OUT/log.jsonl``, redraws ``OUT/curves.png``
(at most every :data:`PLOT_EVERY_S` seconds, and after the last epoch), writes ``OUT/latest.pt`` and, when the validation MPVPE (or, without a validation set, the
training loss) improved, ``OUT/best.pt``. ``resume=True`` restores model, optimiser, scheduler,
RNG states and the epoch from ``latest.pt``; because the sampler and the DataLoader workers are
seeded from ``(seed, epoch)`` and the global RNG state is restored, the resumed run computes the
same losses and weights as an uninterrupted run (on CPU, with ``deterministic=True``).

Runs on CUDA when present; under ``torchrun`` it trains data-parallel (:mod:`eqhand.distributed`).

**The steps.** :func:`train` is set-up (the run folder, :mod:`eqhand.run_folder`; the seeds,
:mod:`eqhand.reproducible`; model, loss, Adam and schedule, resume: ``_set_up``), then per epoch
``_train_epoch`` (``_step`` per batch), ``_validate`` and ``_save`` (log, ``best.pt``,
``latest.pt``, plot, progress line); the state they share is one ``_Run``.

``cfg.precision`` (:mod:`eqhand.precision`): bf16 autocast around each forward pass only; recorded
in ``extra["precision"]``, kept on resume. ``TrainResult.timing`` (:mod:`eqhand.part_clock`): seconds
of set_up, data, step, validate, save, plot; each log line has its ``step_s``, ``data_s``, ``val_s``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader, Dataset

from eqhand import checkpoint as ckpt_io
from eqhand.run_log import LOG_NAME, PLOT_NAME, plot_curves, read_log, write_log
from eqhand.errors import EqhandError, UsageError
from eqhand.distributed import (DistContext, all_reduce_sum, barrier, init_from_env, local_batch_size,
                                make_sampler, wrap_model)
from eqhand.blueprint import Blueprint, resolve
from eqhand.data.batches import collate
from eqhand.data.resize import resize_images
from eqhand.evaluate import evaluate_model
from eqhand.hand.handedness import batch_to_right_hand
from eqhand.losses import HandLoss
from eqhand.part_clock import PartClock
from eqhand.precision import autocast, describe, precision_record, resumed_precision
from eqhand.augment import Augment, augment_images, epoch_generator
from eqhand.lr_schedule import make_scheduler
from eqhand.presets import TrainConfig
from eqhand.registry import MODELS
from eqhand.reproducible import deterministic, seed_everything, seed_worker
from eqhand.train_inputs import camera_stats, joint_regressor_and_rest, open_sets
from eqhand.run_folder import claim_run_folder, note_config_changes, refuse_other_run, repair_best, unclaim_new_folder

__all__ = [
    "TrainResult",
    "TrainingDiverged",
    "train",
    "model_config_of",
    "read_log",
    "plot_curves",
    "LOG_NAME",
    "PLOT_NAME",
    "TIME_KEYS",
]

#: The curves are redrawn after an epoch when this many seconds passed since the last drawing, and
#: always after the last epoch (drawing takes a fraction of a second; tiny runs would be dominated by it).
PLOT_EVERY_S = 20.0
#: The log line's keys that are measured seconds (they differ run to run; everything else is reproducible).
TIME_KEYS = ("time_s", "step_s", "data_s", "val_s")

class TrainingDiverged(EqhandError, FloatingPointError):
    """The training loss became NaN or infinite: the settings (learning rate, clipping) are the user's to change."""


@dataclasses.dataclass
class TrainResult:
    """What :func:`train` returns: the run directory, per-epoch history, best record and the model."""

    out_dir: Path
    history: list[dict[str, Any]]
    best: dict[str, Any]
    latest_path: Path
    best_path: Path
    model: nn.Module
    config: TrainConfig
    global_step: int
    precision: str = "fp32"
    timing: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)


# ---------------------------------------------------------------------------------------------
# models and the mesh template

def model_config_of(cfg: TrainConfig) -> dict[str, Any]:
    """The JSON-able model description stored in checkpoints: ``{"name", "preset", "overrides"}``.

    For the registry's models the training ``image_size`` is passed to the model too (the
    baselines' flatten layer is built for one image size); ``model_overrides`` win over it.
    """
    overrides = dict(cfg.model_overrides)
    if cfg.model in MODELS:
        overrides = {"image_size": cfg.image_size, **overrides}
    return {"name": cfg.model, "preset": cfg.model_preset, "overrides": overrides}


# ---------------------------------------------------------------------------------------------
# the loop

def _is_better(value: float, best: Mapping[str, Any]) -> bool:
    return "value" not in best or value < best["value"]


@dataclasses.dataclass
class _Run:
    """One run's state between the steps: what set-up built and what the epochs update."""

    cfg: TrainConfig
    ctx: DistContext
    out: Path
    mesh_hash: str
    model_config: dict[str, Any]
    model: nn.Module
    loss_fn: HandLoss
    optimizer: torch.optim.Optimizer
    scheduler: Any
    train_set: Dataset
    val_set: Dataset | None
    extra: dict[str, Any]
    progress: bool
    precision: str = "fp32"
    clock: PartClock = dataclasses.field(default_factory=PartClock)
    augment: Augment = dataclasses.field(default_factory=Augment)
    augment_stream: torch.Generator | None = None  # the epoch's draws (eqhand.augment.epoch_generator)
    start_epoch: int = 0
    global_step: int = 0
    history: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    best: dict[str, Any] = dataclasses.field(default_factory=dict)
    last_plot: float = -math.inf

    @property
    def latest(self) -> Path:
        return self.out / ckpt_io.LATEST

    @property
    def best_path(self) -> Path:
        return self.out / ckpt_io.BEST


def train(cfg: TrainConfig, *, out_dir: str | os.PathLike, data: str | os.PathLike | None = None,
          train_set: Dataset | None = None, val_set: Dataset | None = None, resume: bool = False,
          overwrite: bool = False, blueprint: Blueprint | None = None, ctx: DistContext | None = None,
          progress: bool = True, stop_after_epochs: int | None = None, train_split: str = "train",
          init_checkpoint: str | os.PathLike | None = None) -> TrainResult:
    """Train one model; see the module docstring.

    **Arguments:**

    - ``cfg``: the :class:`eqhand.presets.TrainConfig` (``eqhand.presets.get_preset(...)``).
    - ``out_dir``: where ``log.jsonl``, ``curves.png``, ``latest.pt`` and ``best.pt`` go.
    - ``data``: a directory written by ``eqhand data synth`` (``train`` and ``val`` splits), or give
      ``train_set`` (and optionally ``val_set``) as datasets of sample dicts.
    - ``resume``: continue from ``out_dir/latest.pt`` (a fresh start when there is none).
    - ``overwrite``: start afresh even though ``out_dir`` holds a checkpoint (else that is refused).
    - ``blueprint``: how the model is built from its config and the mesh it predicts
      (:class:`eqhand.blueprint.Blueprint`; default: the registry's models on the hand template).
    - ``ctx``: the distributed context (default: from torchrun's environment, or one process).
    - ``stop_after_epochs``: stop (as if interrupted) once this many epochs are complete.
    - ``train_split``: the split of ``data`` to train on (``train``; for Ge et al.'s real set its
      500-sample training split, joints only when the meshes are absent).
    - ``init_checkpoint``: start from this checkpoint's weights (fine-tuning, e.g. a synthetic-trained
      model on real data); ignored when resuming from ``out_dir/latest.pt``.

    Left hands are trained as mirrored right hands (:func:`eqhand.hand.handedness.batch_to_right_hand`).
    Samples without a mesh (``has_mesh`` False) are trained with the joint loss through the joint
    regressor plus the Laplacian term against the template (:class:`eqhand.losses.HandLoss`); the
    regressor is saved in the checkpoint (``extra["joint_regressor"]``, with the topology hash).

    The steps: :func:`_prepare_folder`, :func:`_set_up` (model, loss, optimiser, resume), then per
    epoch :func:`_train_epoch`, :func:`_validate` and :func:`_save` (log, checkpoints, plot, line).
    """
    cfg = dataclasses.replace(cfg).validate()
    out = Path(out_dir)
    ctx = ctx or init_from_env()
    bp = resolve(blueprint)
    train_set, val_set, created = _prepare_folder(cfg, out, ctx, data=data, train_set=train_set, val_set=val_set,
                                                  train_split=train_split, resume=resume, overwrite=overwrite)
    clock = PartClock()
    with deterministic(cfg.deterministic):
        with clock.part("set_up"):
            run = _set_up(cfg, out, ctx, bp, train_set, val_set, created=created, resume=resume, progress=progress,
                          init_checkpoint=init_checkpoint)
        run.clock = clock
        ddp_model = wrap_model(run.model, ctx)
        sampler = make_sampler(train_set, ctx, seed=cfg.seed)
        last_epoch = cfg.epochs if stop_after_epochs is None else min(cfg.epochs, stop_after_epochs)
        for epoch in range(run.start_epoch, last_epoch):
            if _steps_done(run):
                break
            record = _train_epoch(run, ddp_model, sampler, epoch)
            final = epoch + 1 == last_epoch or _steps_done(run)
            if ctx.is_main:
                _validate(run, record, final)
                _save(run, record, final)
            barrier(ctx)
    return TrainResult(out_dir=out, history=run.history, best=run.best, latest_path=run.latest,
                       best_path=run.best_path, model=run.model, config=cfg, global_step=run.global_step,
                       precision=run.precision, timing=clock.as_dict())


def _steps_done(run: _Run) -> bool:
    return run.cfg.max_steps is not None and run.global_step >= run.cfg.max_steps


def _prepare_folder(cfg: TrainConfig, out: Path, ctx: DistContext, *, data: str | os.PathLike | None,
                    train_set: Dataset | None, val_set: Dataset | None, train_split: str, resume: bool,
                    overwrite: bool) -> tuple[Dataset, Dataset | None, bool]:
    """Refuse a run folder that holds another run, open the data (before creating OUT: bad data leaves
    nothing), claim the folder (:mod:`eqhand.run_folder`); returns the sets and whether OUT is new."""
    if ctx.is_main:
        refuse_other_run(out, resume=resume, overwrite=overwrite)
    train_set, val_set = open_sets(cfg, data, train_set, val_set, train_split)
    created = not out.exists()
    if ctx.is_main:
        claim_run_folder(out, resume=resume, overwrite=overwrite)
    barrier(ctx)
    return train_set, val_set, created


def _build_model(cfg: TrainConfig, mcfg: dict[str, Any], bp: Blueprint, out: Path, ctx: DistContext,
                 created: bool) -> nn.Module:
    """``bp.build(mcfg)``; a constructor refusing the settings is the user's to change (a UsageError),
    and a run folder this call created is removed again."""
    try:
        return bp.build(mcfg)
    except (ValueError, TypeError) as exc:
        if created and ctx.is_main:  # leave no run folder behind: only what this call wrote is removed
            unclaim_new_folder(out)
        raise UsageError(f"cannot build model {cfg.model!r} with these settings: {exc}",
                         fix="change the option it names (eqhand train --help)") from None


def _set_up(cfg: TrainConfig, out: Path, ctx: DistContext, bp: Blueprint, train_set: Dataset,
            val_set: Dataset | None, *, created: bool, resume: bool, progress: bool,
            init_checkpoint: str | os.PathLike | None) -> _Run:
    """Seed, build the model, the loss (with the joint regressor), Adam and the schedule; start from
    ``init_checkpoint`` or resume from ``OUT/latest.pt``."""
    mcfg = model_config_of(cfg)
    seed_everything(cfg.seed)
    model = _build_model(cfg, mcfg, bp, out, ctx, created).to(ctx.device)
    neighbours, topology_hash = bp.mesh.neighbours, bp.mesh.topology_hash
    regressor, rest = joint_regressor_and_rest(len(neighbours))
    loss_fn = HandLoss(neighbours, regressor.weights if regressor else np.zeros((21, len(neighbours))),
                       rest, lambda_v=cfg.lambda_v, lambda_l=cfg.lambda_l, unit_mm=cfg.loss_unit_mm).to(ctx.device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    scheduler = make_scheduler(optimizer, schedule=cfg.lr_schedule, epochs=cfg.epochs, warmup_epochs=cfg.warmup_epochs,
                               lr_step_epochs=cfg.lr_step_epochs, lr_gamma=cfg.lr_gamma)
    extra = {"camera": camera_stats(train_set), "train_samples": len(train_set)}  # type: ignore[arg-type]
    if regressor is not None and regressor.topology_hash == topology_hash:
        extra["joint_regressor"] = regressor.to_dict()
    extra["precision"] = precision_record(cfg.precision, ctx.device)
    run = _Run(cfg=cfg, ctx=ctx, out=out, mesh_hash=topology_hash, model_config=mcfg, model=model, loss_fn=loss_fn,
               optimizer=optimizer, scheduler=scheduler, train_set=train_set, val_set=val_set, extra=extra,
               progress=progress, precision=extra["precision"]["used"], augment=Augment.from_dict(cfg.augment))
    resuming = resume and run.latest.exists()
    if init_checkpoint is not None and not resuming:
        init = ckpt_io.load_checkpoint(init_checkpoint, map_location=ctx.device)
        ckpt_io.restore(init, model, model_config=mcfg, topology_hash=topology_hash, restore_rng=False)
        extra["init_checkpoint"] = str(init_checkpoint)
    if resuming:
        _resume(run)
    elif resume and ctx.is_main and progress:
        print(f"eqhand train: no checkpoint in {out}, starting from epoch 0", file=sys.stderr)
    if ctx.is_main and progress:
        print(f"eqhand train: {describe(run.extra['precision'])}", file=sys.stderr)
    return run


def _resume(run: _Run) -> None:
    """Model, optimiser, schedule, RNG states, epoch, step, best record and history from ``OUT/latest.pt``."""
    # a damaged latest.pt falls back to a best.pt that verifies (and is replaced by its copy), with a notice
    ck = ckpt_io.resume_checkpoint(run.out, map_location=run.ctx.device, repair=run.ctx.is_main)
    run.start_epoch = ckpt_io.restore(ck, run.model, run.optimizer, run.scheduler, model_config=run.model_config,
                                      topology_hash=run.mesh_hash)
    run.global_step, run.best = int(ck["global_step"]), dict(ck["best"])
    run.history = [r for r in read_log(run.out) if r["epoch"] <= run.start_epoch]
    saved = resumed_precision(ck.get("extra", {}).get("precision"))
    if saved["used"] != run.precision and run.ctx.is_main:
        print(f"eqhand train: resuming in {saved['used']}, as the run was trained (asked: {run.cfg.precision})",
              file=sys.stderr)
    run.precision, run.extra["precision"] = saved["used"], saved
    if run.ctx.is_main:
        note_config_changes(ck["train_config"], run.cfg.to_dict())
        repair_best(ck, run.latest, run.best_path)


def _train_epoch(run: _Run, ddp_model: nn.Module, sampler: Any, epoch: int) -> dict[str, Any]:
    """One pass over the sampler's permutation for ``epoch``; returns the epoch's log record (losses summed over ranks)."""
    cfg, ctx = run.cfg, run.ctx
    sampler.set_epoch(epoch)
    gen = torch.Generator().manual_seed(cfg.seed * 100_003 + epoch)
    loader = DataLoader(run.train_set, batch_size=local_batch_size(cfg.batch_size, ctx), sampler=sampler,
                        collate_fn=collate, num_workers=cfg.num_workers, generator=gen, drop_last=False,
                        worker_init_fn=functools.partial(seed_worker, base=cfg.seed * 7919 + epoch),
                        pin_memory=ctx.device.type == "cuda")
    w_l = 0.0 if epoch < cfg.laplacian_from_epoch else cfg.lambda_l
    lr = run.optimizer.param_groups[0]["lr"]
    run.augment_stream = epoch_generator(cfg.seed, epoch)
    ddp_model.train()
    sums = torch.zeros(4, dtype=torch.float64, device=ctx.device)  # n, total, vertex, laplacian
    t0, clock = time.perf_counter(), run.clock
    step0, data0 = clock.wall("step"), clock.wall("data")
    steps = 0
    bar = _progress(loader, f"{cfg.model} {epoch + 1}/{cfg.epochs}", run.progress and ctx.is_main)
    batches = iter(bar)
    while True:
        with clock.part("data"):
            batch = next(batches, None)
        if batch is None:
            break
        with clock.part("step"):
            sums += _step(run, ddp_model, batch, w_l, epoch, lr)
        steps += 1
        run.global_step += 1
        if hasattr(bar, "set_postfix"):
            bar.set_postfix(loss=f"{float(sums[1] / sums[0]):.4g}", Lv=f"{float(sums[2] / sums[0]):.4g}",
                            Ll=f"{float(sums[3] / sums[0]):.4g}")
        if _steps_done(run):
            break
    run.scheduler.step()
    tot = all_reduce_sum(sums, ctx)
    return {"epoch": epoch + 1, "lr": lr, "laplacian_weight": w_l,
            "loss": float(tot[1] / tot[0]), "vertex": float(tot[2] / tot[0]), "laplacian": float(tot[3] / tot[0]),
            "steps": steps, "global_step": run.global_step, "samples": int(tot[0]),
            "time_s": round(time.perf_counter() - t0, 3), "step_s": round(clock.wall("step") - step0, 3),
            "data_s": round(clock.wall("data") - data0, 3)}


def _step(run: _Run, ddp_model: nn.Module, batch: Mapping[str, Any], w_l: float, epoch: int,
          lr: float) -> torch.Tensor:
    """One optimiser step on ``batch``; returns ``(n, n * total, n * vertex, n * laplacian)`` float64."""
    cfg, dev = run.cfg, run.ctx.device
    batch = batch_to_right_hand(batch)  # left hands as mirrored right hands (same tensors if none)
    images = resize_images(batch["image"].to(dev, non_blocking=True), cfg.image_size)
    images = augment_images(images, run.augment, run.augment_stream)  # the batch itself when augment is off
    target = batch["vertices"].to(dev, non_blocking=True)
    with autocast(run.precision, dev):
        pred = ddp_model(images)
    losses = run.loss_fn(pred.float(), target, joints=batch.get("joints3d"), has_mesh=batch.get("has_mesh"),
                         laplacian_weight=w_l)
    if not torch.isfinite(losses["total"]):
        raise TrainingDiverged(
            f"training loss became {float(losses['total'])} at epoch {epoch + 1}, step {run.global_step + 1}; "
            f"lower the learning rate (lr={lr:g}) or set grad_clip")
    run.optimizer.zero_grad(set_to_none=True)
    losses["total"].backward()
    if cfg.grad_clip is not None:
        nn.utils.clip_grad_norm_(run.model.parameters(), cfg.grad_clip)
    run.optimizer.step()
    n = images.shape[0]
    return torch.stack([torch.tensor(float(n), dtype=torch.float64, device=dev)] +
                       [losses[k].detach().double() * n for k in ("total", "vertex", "laplacian")])


def _validate(run: _Run, record: dict[str, Any], final: bool) -> None:
    """Add ``record["val"]`` (the validation metrics) every ``val_every`` epochs and after the last."""
    cfg = run.cfg
    if run.val_set is not None and (record["epoch"] % cfg.val_every == 0 or final):
        before = run.clock.wall("validate")
        with run.clock.part("validate"):
            record["val"] = evaluate_model(run.model, run.val_set, image_size=cfg.image_size,
                                           batch_size=cfg.val_batch_size)
        record["val_s"] = round(run.clock.wall("validate") - before, 3)


def _save(run: _Run, record: dict[str, Any], final: bool) -> None:
    """Rank 0 after an epoch: the history and best record, the log, ``best.pt`` (when improved) and
    ``latest.pt``, the curves (every :data:`PLOT_EVERY_S` seconds and after the last epoch) and a line."""
    cfg = run.cfg
    run.history.append(record)
    vkey = "mpvpe" if "mpvpe" in record.get("val", {}) else "mpjpe"  # joints-only data: MPJPE
    score = record["val"][vkey] if "val" in record else record["loss"]
    improved = ("val" in record or run.val_set is None) and _is_better(score, run.best)
    if improved:
        run.best = {"epoch": record["epoch"], "metric": f"val_{vkey}" if "val" in record else "train_loss",
                    "value": score}
    with run.clock.part("save"):
        _write_run(run, record, improved)
    if final or time.perf_counter() - run.last_plot >= PLOT_EVERY_S:
        with run.clock.part("plot"):
            plot_curves(run.history, run.out / PLOT_NAME, title=f"{cfg.model} ({cfg.preset} preset)")
        run.last_plot = time.perf_counter()
    if run.progress:
        v = f", val {vkey.upper()} {record['val'][vkey]:.2f} mm" if "val" in record else ""
        print(f"[{cfg.model}] epoch {record['epoch']}/{cfg.epochs}: loss {record['loss']:.4g} "
              f"(Lv {record['vertex']:.4g}, Ll {record['laplacian']:.4g}), lr {record['lr']:.2g}{v}", flush=True)


def _write_run(run: _Run, record: dict[str, Any], improved: bool) -> None:
    """The log, then ``best.pt`` (when improved), then ``latest.pt``."""
    cfg = run.cfg
    # the log first: after a crash between the two, resume drops log lines past the checkpoint
    write_log(run.out, run.history)
    payload = ckpt_io.make_checkpoint(model=run.model, model_config=run.model_config, topology_hash=run.mesh_hash,
                                      epoch=record["epoch"], global_step=run.global_step, optimizer=run.optimizer,
                                      scheduler=run.scheduler, train_config=cfg.to_dict(), metrics=record,
                                      best=run.best, extra=run.extra)
    # best first: after a crash between the two writes, best.pt is never older than the best
    # latest.pt records (resume repeats the epoch and rewrites both)
    if improved:
        ckpt_io.atomic_torch_save(payload, run.best_path)
    ckpt_io.atomic_torch_save(payload, run.latest)


def _progress(loader: DataLoader, desc: str, enabled: bool) -> Any:
    if not enabled:
        return loader
    from tqdm.auto import tqdm

    return tqdm(loader, desc=desc, leave=False, dynamic_ncols=True, file=sys.stderr)
