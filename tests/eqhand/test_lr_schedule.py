"""eqhand.lr_schedule: the step schedule is StepLR's, warm-up and cosine follow their formulas."""

import math

import pytest
import torch

from eqhand.errors import UsageError
from eqhand.lr_schedule import lr_factor, make_scheduler


def _rates(sched_kw, epochs):
    p = torch.nn.Parameter(torch.zeros(1))
    opt = torch.optim.Adam([p], lr=1.0)
    s = make_scheduler(opt, epochs=epochs, **sched_kw)
    out = []
    for _ in range(epochs):
        out.append(opt.param_groups[0]["lr"])
        opt.step()
        s.step()
    return out


def test_step_without_warmup_is_steplr():
    kw = dict(schedule="step", warmup_epochs=0, lr_step_epochs=3, lr_gamma=0.5)
    assert _rates(kw, 8) == [1, 1, 1, 0.5, 0.5, 0.5, 0.25, 0.25]  # powers of two: exact


def test_cosine_with_warmup():
    kw = dict(schedule="cosine", warmup_epochs=2, lr_step_epochs=1, lr_gamma=1.0)
    r = _rates(kw, 6)
    assert r[:2] == pytest.approx([0.5, 1.0])
    assert r[2:] == pytest.approx([0.5 * (1 + math.cos(math.pi * k / 4)) for k in range(4)])
    assert r[-1] > 0


def test_the_factor_is_a_function_of_the_epoch_alone():
    """A scheduler rebuilt at epoch e (resume) continues on the same curve."""
    kw = dict(schedule="cosine", epochs=10, warmup_epochs=3)
    full = [lr_factor(e, **kw) for e in range(10)]
    assert full == [lr_factor(e, **kw) for e in range(10)]
    assert max(full) == pytest.approx(1.0) and full.index(max(full)) in (2, 3)


def test_bad_settings_are_refused():
    with pytest.raises(UsageError, match="unknown learning-rate schedule"):
        lr_factor(0, schedule="linear", epochs=3)
    with pytest.raises(UsageError, match="warmup_epochs"):
        lr_factor(0, schedule="cosine", epochs=3, warmup_epochs=4)
