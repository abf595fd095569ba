r"""Learning-rate schedules, stepped once per epoch: the paper's step decay, or warm-up then cosine.

With ``E`` epochs, base rate ``lr`` and ``W = warmup_epochs``, the rate of epoch ``e`` (0-based) is
``lr * factor(e)``:

* ``step`` (the paper's, and every schedule's before the ``real`` one): ``factor(e) =
  lr_gamma ** floor(e / lr_step_epochs)`` (``StepLR``); a warm-up multiplies it by ``(e + 1) / W``
  for ``e < W``.
* ``cosine``: ``(e + 1) / W`` for ``e < W``, then ``(1 + cos(pi (e - W) / (E - W))) / 2``, which is 1
  at the first epoch after the warm-up and falls to ``(1 + cos(pi (E - W - 1) / (E - W))) / 2 > 0``
  at the last.

``factor`` is a pure function of the epoch, so a resumed run (the scheduler's state restored, or
rebuilt at the resumed epoch) continues on the same curve.
"""

from __future__ import annotations

import math

import torch

from eqhand.errors import UsageError

__all__ = ["LR_SCHEDULES", "lr_factor", "make_scheduler"]

LR_SCHEDULES = ("step", "cosine")


def lr_factor(epoch: int, *, schedule: str, epochs: int, warmup_epochs: int = 0, lr_step_epochs: int = 1,
              lr_gamma: float = 1.0) -> float:
    """The multiplier of the base learning rate at ``epoch`` (module docstring)."""
    if schedule not in LR_SCHEDULES:
        raise UsageError(f"unknown learning-rate schedule {schedule!r}", expected=f"one of {list(LR_SCHEDULES)}",
                         fix="--set lr_schedule=\"cosine\"")
    if not 0 <= warmup_epochs <= max(epochs, 1):
        raise UsageError(f"warmup_epochs={warmup_epochs} must be in [0, epochs={epochs}]",
                         fix="shorten the warm-up or train longer")
    warm = (epoch + 1) / warmup_epochs if epoch < warmup_epochs else 1.0
    if schedule == "step":
        return warm * lr_gamma ** (epoch // lr_step_epochs)
    if epoch < warmup_epochs:
        return warm
    span = max(epochs - warmup_epochs, 1)
    return 0.5 * (1.0 + math.cos(math.pi * (epoch - warmup_epochs) / span))


def make_scheduler(optimizer: torch.optim.Optimizer, *, schedule: str, epochs: int, warmup_epochs: int,
                   lr_step_epochs: int, lr_gamma: float) -> torch.optim.lr_scheduler.LRScheduler:
    """The per-epoch scheduler of ``schedule``: ``StepLR`` for ``step`` without warm-up (the state older
    checkpoints hold), otherwise a ``LambdaLR`` of :func:`lr_factor`."""
    if schedule == "step" and warmup_epochs == 0:
        return torch.optim.lr_scheduler.StepLR(optimizer, step_size=lr_step_epochs, gamma=lr_gamma)
    lr_factor(0, schedule=schedule, epochs=epochs, warmup_epochs=warmup_epochs)  # refuse bad settings now

    def factor(e: int) -> float:
        return lr_factor(e, schedule=schedule, epochs=epochs, warmup_epochs=warmup_epochs,
                         lr_step_epochs=lr_step_epochs, lr_gamma=lr_gamma)

    return torch.optim.lr_scheduler.LambdaLR(optimizer, factor)
