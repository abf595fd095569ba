r"""The training loop: Adam on ``lambda_v L_v + lambda_l L_l`` (Eq. 1 + Eq. 2) with a StepLR schedule.

One epoch: the sampler's permutation (seeded with ``seed + epoch``) is cut into global batches of
``batch_size`` images ``(B, 3, H, W)`` and true meshes ``(B, 954, 3)`` (mm, root-relative); each
batch's images are resized to ``image_size``, the model predicts ``(B, 954, 3)``, the loss is
back-propagated and Adam steps; the learning rate is multiplied by ``lr_gamma`` every
``lr_step_epochs`` epochs. No data augmentation (the paper's section 3.7).

After each epoch rank 0 appends a JSON line to ``OUT/log.jsonl``, redraws ``OUT/curves.png``
(at most every :data:`PLOT_EVERY_S` seconds, and after the last epoch), writes ``OUT/latest.pt`` and, when the validation MPVPE (or, without a validation set, the
training loss) improved, ``OUT/best.pt``. ``resume=True`` restores model, optimiser, scheduler,
RNG states and the epoch from ``latest.pt``; because the sampler and the DataLoader workers are
seeded from ``(seed, epoch)`` and the global RNG state is restored, the resumed run computes the
same losses and weights as an uninterrupted run (on CPU, with ``deterministic=True``).

Runs on CUDA when present; under ``torchrun`` it trains data-parallel (:mod:`eqhand.distributed`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import math
import os
import random
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader, Dataset, Subset

from eqhand import checkpoint as ckpt_io
from eqhand.checkpoint import atomic_write_text, temp_file
from eqhand.distributed import (DistContext, all_reduce_sum, barrier, init_from_env, local_batch_size,
                                make_sampler, wrap_model)
from eqhand.evaluate import collate, evaluate_model, open_split, resize_images
from eqhand.losses import MeshLoss
from eqhand.presets import TrainConfig
from eqhand.registry import MODELS, build_model

__all__ = [
    "TrainResult",
    "train",
    "seed_everything",
    "deterministic",
    "model_config_of",
    "build_model_from_config",
    "model_from_checkpoint",
    "template_info",
    "read_log",
    "plot_curves",
    "LOG_NAME",
    "PLOT_NAME",
]

LOG_NAME = "log.jsonl"
PLOT_NAME = "curves.png"
#: The curves are redrawn after an epoch when this many seconds passed since the last drawing, and
#: always after the last epoch (drawing takes a fraction of a second; tiny runs would be dominated by it).
PLOT_EVERY_S = 20.0

ModelFn = Callable[[Mapping[str, Any]], nn.Module]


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


# ---------------------------------------------------------------------------------------------
# reproducibility

def seed_everything(seed: int) -> None:
    """Seed python's ``random``, numpy's global generator and torch (CPU and CUDA)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


@contextlib.contextmanager
def deterministic(enabled: bool = True) -> Iterator[None]:
    """``torch.use_deterministic_algorithms(True)`` inside the block, the previous setting after it.

    On CUDA it sets ``CUBLAS_WORKSPACE_CONFIG`` and uses ``warn_only`` (some CUDA kernels have no
    deterministic version); on the CPU it is strict.
    """
    if not enabled:
        yield
        return
    prev = torch.are_deterministic_algorithms_enabled()
    prev_warn = torch.is_deterministic_algorithms_warn_only_enabled()
    prev_bench = torch.backends.cudnn.benchmark
    cuda = torch.cuda.is_available()
    if cuda:
        os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    torch.use_deterministic_algorithms(True, warn_only=cuda)
    torch.backends.cudnn.benchmark = False
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(prev, warn_only=prev_warn)
        torch.backends.cudnn.benchmark = prev_bench


def _seed_worker(worker_id: int, base: int) -> None:
    s = (base + 1_000_003 * worker_id) % 2**32
    random.seed(s)
    np.random.seed(s)
    torch.manual_seed(s)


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


def build_model_from_config(model_config: Mapping[str, Any]) -> nn.Module:
    """``eqhand.registry.build_model(name, size, **overrides)`` (the size is stored as ``"preset"``)."""
    return build_model(model_config["name"], model_config["preset"], **dict(model_config.get("overrides", {})))


def template_info() -> dict[str, Any]:
    """The mesh template's ``neighbours`` (one index list per vertex), ``faces`` ``(F, 3)`` and ``topology_hash``."""
    from eqhand.hand.template import template

    t = template()
    return {"neighbours": [list(map(int, n)) for n in t.neighbours()],
            "faces": torch.tensor(np.array(t.faces, dtype=np.int64)),
            "topology_hash": str(t.topology_hash())}


def model_from_checkpoint(checkpoint: str | os.PathLike | Mapping[str, Any], *, device: torch.device | str | None = None,
                          model_fn: ModelFn | None = None, topology_hash: str | None = None) -> tuple[nn.Module, dict[str, Any]]:
    """Rebuild the model a checkpoint describes, load its weights, put it in eval mode.

    ``topology_hash`` defaults to the current template's; a checkpoint trained on another mesh is
    refused (:class:`eqhand.checkpoint.CheckpointMismatch`).
    """
    ck = dict(checkpoint) if isinstance(checkpoint, Mapping) else ckpt_io.load_checkpoint(checkpoint)
    if topology_hash is None:
        topology_hash = template_info()["topology_hash"]
    fn = model_fn or build_model_from_config
    model = fn(ck["model_config"])
    ckpt_io.restore(ck, model, topology_hash=topology_hash, model_config=ck["model_config"], restore_rng=False)
    dev = torch.device(device) if device is not None else _default_device()
    return model.to(dev).eval(), ck


def _default_device() -> torch.device:
    return torch.device("cuda") if torch.cuda.is_available() else torch.device("cpu")


# ---------------------------------------------------------------------------------------------
# the log and the plot

def _atomic_write_text(path: Path, text: str) -> None:
    atomic_write_text(path, text)


def read_log(out_dir: str | os.PathLike) -> list[dict[str, Any]]:
    """The per-epoch records of ``OUT/log.jsonl`` (empty when there is none)."""
    p = Path(out_dir) / LOG_NAME
    if not p.is_file():
        return []
    return [json.loads(line) for line in p.read_text().splitlines() if line.strip()]


def _write_log(out_dir: Path, history: list[dict[str, Any]]) -> None:
    _atomic_write_text(out_dir / LOG_NAME, "".join(json.dumps(r) + "\n" for r in history))


def plot_curves(history: list[dict[str, Any]], path: str | os.PathLike, title: str = "") -> Path:
    """Training curves (total / vertex / Laplacian loss, log scale; validation MPVPE) as a PNG."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    path = Path(path)
    fig = Figure(figsize=(9, 3.6), dpi=100)
    ax1, ax2 = fig.subplots(1, 2)
    ep = [r["epoch"] for r in history]
    for key, label in (("loss", "total"), ("vertex", "vertex $L_v$"), ("laplacian", "Laplacian $L_l$")):
        ys = [r[key] for r in history]
        if any(y > 0 for y in ys):
            ax1.plot(ep, ys, label=label)
    ax1.set_yscale("log")
    ax1.set_xlabel("epoch")
    ax1.set_ylabel("training loss (mm$^2$)")
    ax1.legend(fontsize=8)
    val = [(r["epoch"], r["val"]["mpvpe"]) for r in history if r.get("val")]
    if val:
        ax2.plot([v[0] for v in val], [v[1] for v in val], marker="o", label="val MPVPE")
        pa = [(r["epoch"], r["val"]["pa_mpvpe"]) for r in history if r.get("val")]
        ax2.plot([v[0] for v in pa], [v[1] for v in pa], marker=".", label="val PA-MPVPE")
        ax2.legend(fontsize=8)
    ax2.set_xlabel("epoch")
    ax2.set_ylabel("mesh error (mm)")
    if title:
        fig.suptitle(title)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.14, top=0.86, wspace=0.3)  # (tight_layout costs ~1 s)
    fd, tmp = temp_file(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    os.close(fd)
    fig.savefig(tmp, format="png")
    os.replace(tmp, path)
    return path


def _camera_stats(dataset: Dataset, n: int = 64) -> dict[str, float]:
    """Mean focal length (as a fraction of the image width) and hand-centroid depth, for predict's overlay."""
    fx, depth = [], []
    for i in range(min(n, len(dataset))):  # type: ignore[arg-type]
        s = dataset[i]
        if "K" in s and "vertices_cam" in s and "image" in s:
            fx.append(float(torch.as_tensor(s["K"])[0, 0]) / float(torch.as_tensor(s["image"]).shape[-1]))
            depth.append(float(torch.as_tensor(s["vertices_cam"])[:, 2].mean()))
    if not fx:
        return {}
    return {"fx_over_width": float(np.mean(fx)), "centroid_depth_mm": float(np.mean(depth))}


# ---------------------------------------------------------------------------------------------
# the loop

def _open_sets(cfg: TrainConfig, data: str | os.PathLike | None, train_set: Dataset | None,
               val_set: Dataset | None) -> tuple[Dataset, Dataset | None]:
    if train_set is None:
        if data is None:
            raise ValueError("train: give a data directory (data=...) or a train_set")
        train_set = open_split(data, "train", size=cfg.image_size)
        if val_set is None and cfg.val_split:
            try:
                val_set = open_split(data, cfg.val_split, size=cfg.image_size)
            except FileNotFoundError:
                val_set = None
    if cfg.max_train_samples is not None and cfg.max_train_samples < len(train_set):  # type: ignore[arg-type]
        train_set = Subset(train_set, range(cfg.max_train_samples))
    if len(train_set) == 0:  # type: ignore[arg-type]
        raise ValueError("train: the training set is empty")
    return train_set, val_set


def _is_better(value: float, best: Mapping[str, Any]) -> bool:
    return "value" not in best or value < best["value"]


def train(cfg: TrainConfig, *, out_dir: str | os.PathLike, data: str | os.PathLike | None = None,
          train_set: Dataset | None = None, val_set: Dataset | None = None, resume: bool = False,
          overwrite: bool = False, model_fn: ModelFn | None = None, neighbours: object | None = None,
          topology_hash: str | None = None, ctx: DistContext | None = None, progress: bool = True,
          stop_after_epochs: int | None = None) -> TrainResult:
    """Train one model; see the module docstring.

    **Arguments:**

    - ``cfg``: the :class:`eqhand.presets.TrainConfig` (``eqhand.presets.get_preset(...)``).
    - ``out_dir``: where ``log.jsonl``, ``curves.png``, ``latest.pt`` and ``best.pt`` go.
    - ``data``: a directory written by ``eqhand data synth`` (``train`` and ``val`` splits), or give
      ``train_set`` (and optionally ``val_set``) as datasets of sample dicts.
    - ``resume``: continue from ``out_dir/latest.pt`` (a fresh start when there is none).
    - ``overwrite``: start afresh even though ``out_dir`` holds a checkpoint (else that is refused).
    - ``model_fn``: builds the model from the model config (default ``eqhand.registry.build_model``).
    - ``neighbours``, ``topology_hash``: the mesh's neighbour sets and hash (default: the template's).
    - ``ctx``: the distributed context (default: from torchrun's environment, or one process).
    - ``stop_after_epochs``: stop (as if interrupted) once this many epochs are complete.
    """
    cfg = dataclasses.replace(cfg).validate()
    out = Path(out_dir)
    ctx = ctx or init_from_env()
    if neighbours is None or topology_hash is None:
        info = template_info()
        neighbours = info["neighbours"] if neighbours is None else neighbours
        topology_hash = info["topology_hash"] if topology_hash is None else topology_hash
    latest, best_path = out / ckpt_io.LATEST, out / ckpt_io.BEST
    if ctx.is_main:
        out.mkdir(parents=True, exist_ok=True)
        if latest.exists() and not resume and not overwrite:
            raise FileExistsError(f"{out} already holds a training run ({latest}); pass resume=True (--resume) to "
                                  f"continue it, overwrite=True (--overwrite) to start again, or another out_dir")
    barrier(ctx)

    train_set, val_set = _open_sets(cfg, data, train_set, val_set)
    mcfg = model_config_of(cfg)
    fn = model_fn or build_model_from_config
    with deterministic(cfg.deterministic):
        seed_everything(cfg.seed)
        model = fn(mcfg).to(ctx.device)
        loss_fn = MeshLoss(neighbours, lambda_v=cfg.lambda_v, lambda_l=cfg.lambda_l,
                           unit_mm=cfg.loss_unit_mm).to(ctx.device)
        optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        scheduler = torch.optim.lr_scheduler.StepLR(optimizer, step_size=cfg.lr_step_epochs, gamma=cfg.lr_gamma)
        start_epoch, global_step, history, best = 0, 0, [], {}
        extra = {"camera": _camera_stats(train_set), "train_samples": len(train_set)}  # type: ignore[arg-type]
        if resume and latest.exists():
            ck = ckpt_io.load_checkpoint(latest, map_location=ctx.device)
            start_epoch = ckpt_io.restore(ck, model, optimizer, scheduler, model_config=mcfg,
                                          topology_hash=topology_hash)
            global_step, best = int(ck["global_step"]), dict(ck["best"])
            history = [r for r in read_log(out) if r["epoch"] <= start_epoch]
            _note_config_changes(ck["train_config"], cfg, ctx)
        elif resume and ctx.is_main and progress:
            print(f"eqhand train: no checkpoint in {out}, starting from epoch 0", file=sys.stderr)
        ddp_model = wrap_model(model, ctx)
        sampler = make_sampler(train_set, ctx, seed=cfg.seed)
        per_rank = local_batch_size(cfg.batch_size, ctx)
        last_epoch = cfg.epochs if stop_after_epochs is None else min(cfg.epochs, stop_after_epochs)
        last_plot = -math.inf

        for epoch in range(start_epoch, last_epoch):
            if cfg.max_steps is not None and global_step >= cfg.max_steps:
                break
            sampler.set_epoch(epoch)
            gen = torch.Generator().manual_seed(cfg.seed * 100_003 + epoch)
            loader = DataLoader(train_set, batch_size=per_rank, sampler=sampler, collate_fn=collate,
                                num_workers=cfg.num_workers, generator=gen, drop_last=False,
                                worker_init_fn=functools.partial(_seed_worker, base=cfg.seed * 7919 + epoch),
                                pin_memory=ctx.device.type == "cuda")
            w_l = 0.0 if epoch < cfg.laplacian_from_epoch else cfg.lambda_l
            lr = optimizer.param_groups[0]["lr"]
            ddp_model.train()
            sums = torch.zeros(4, dtype=torch.float64, device=ctx.device)  # n, total, vertex, laplacian
            t0 = time.perf_counter()
            steps = 0
            bar = _progress(loader, f"{cfg.model} {epoch + 1}/{cfg.epochs}", progress and ctx.is_main)
            for batch in bar:
                images = resize_images(batch["image"].to(ctx.device, non_blocking=True), cfg.image_size)
                target = batch["vertices"].to(ctx.device, non_blocking=True)
                pred = ddp_model(images)
                losses = loss_fn(pred, target, laplacian_weight=w_l)
                if not torch.isfinite(losses["total"]):
                    raise FloatingPointError(
                        f"training loss became {float(losses['total'])} at epoch {epoch + 1}, step {global_step + 1}; "
                        f"lower the learning rate (lr={lr:g}) or set grad_clip")
                optimizer.zero_grad(set_to_none=True)
                losses["total"].backward()
                if cfg.grad_clip is not None:
                    nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                optimizer.step()
                n = images.shape[0]
                sums += torch.stack([torch.tensor(float(n), dtype=torch.float64, device=ctx.device)] +
                                    [losses[k].detach().double() * n for k in ("total", "vertex", "laplacian")])
                steps += 1
                global_step += 1
                if hasattr(bar, "set_postfix"):
                    bar.set_postfix(loss=f"{float(sums[1] / sums[0]):.4g}", Lv=f"{float(sums[2] / sums[0]):.4g}",
                                    Ll=f"{float(sums[3] / sums[0]):.4g}")
                if cfg.max_steps is not None and global_step >= cfg.max_steps:
                    break
            scheduler.step()
            tot = all_reduce_sum(sums, ctx)
            record: dict[str, Any] = {
                "epoch": epoch + 1, "lr": lr, "laplacian_weight": w_l,
                "loss": float(tot[1] / tot[0]), "vertex": float(tot[2] / tot[0]), "laplacian": float(tot[3] / tot[0]),
                "steps": steps, "global_step": global_step, "samples": int(tot[0]),
                "time_s": round(time.perf_counter() - t0, 3),
            }
            final = epoch + 1 == last_epoch or (cfg.max_steps is not None and global_step >= cfg.max_steps)
            if ctx.is_main:
                if val_set is not None and ((epoch + 1) % cfg.val_every == 0 or final):
                    record["val"] = evaluate_model(model, val_set, image_size=cfg.image_size,
                                                   batch_size=cfg.val_batch_size)
                history.append(record)
                score = record["val"]["mpvpe"] if "val" in record else record["loss"]
                improved = ("val" in record or val_set is None) and _is_better(score, best)
                if improved:
                    best = {"epoch": epoch + 1, "metric": "val_mpvpe" if "val" in record else "train_loss",
                            "value": score}
                state = dict(model=model, model_config=mcfg, topology_hash=topology_hash, epoch=epoch + 1,
                             global_step=global_step, optimizer=optimizer, scheduler=scheduler,
                             train_config=cfg.to_dict(), metrics=record, best=best, extra=extra)
                # the log first: after a crash between the two, resume drops log lines past the checkpoint
                _write_log(out, history)
                payload = ckpt_io.make_checkpoint(**state)
                ckpt_io.atomic_torch_save(payload, latest)
                if improved:
                    ckpt_io.atomic_torch_save(payload, best_path)
                if final or time.perf_counter() - last_plot >= PLOT_EVERY_S:
                    plot_curves(history, out / PLOT_NAME, title=f"{cfg.model} ({cfg.preset} preset)")
                    last_plot = time.perf_counter()
                if progress:
                    v = f", val MPVPE {record['val']['mpvpe']:.2f} mm" if "val" in record else ""
                    print(f"[{cfg.model}] epoch {epoch + 1}/{cfg.epochs}: loss {record['loss']:.4g} "
                          f"(Lv {record['vertex']:.4g}, Ll {record['laplacian']:.4g}), lr {lr:.2g}{v}", flush=True)
            barrier(ctx)
    return TrainResult(out_dir=out, history=history, best=best, latest_path=latest, best_path=best_path,
                       model=model, config=cfg, global_step=global_step)


def _progress(loader: DataLoader, desc: str, enabled: bool) -> Any:
    if not enabled:
        return loader
    from tqdm.auto import tqdm

    return tqdm(loader, desc=desc, leave=False, dynamic_ncols=True, file=sys.stderr)


def _note_config_changes(saved: Mapping[str, Any], cfg: TrainConfig, ctx: DistContext) -> None:
    if not ctx.is_main:
        return
    now = cfg.to_dict()
    changed = [f"{k}: {saved.get(k)!r} -> {now[k]!r}" for k in now if k in saved and saved[k] != now[k]]
    if changed:
        print("eqhand train: resuming with changed settings: " + "; ".join(changed), file=sys.stderr)


