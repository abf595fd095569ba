"""Every negative control is flagged far above tolerance; every positive control passes."""

from __future__ import annotations

import pytest
import torch

from controls import NEGATIVE, POSITIVE, Control
from eqcheck import check_equivariance


def _run(c: Control):
    return check_equivariance(c.fn, c.inputs, c.in_action, c.out_action, c.elements, name=c.name,
                              stage="negative control" if c.expect != "passed" else "positive control",
                              expected=c.expect, **c.kwargs)


@pytest.mark.parametrize("make", NEGATIVE, ids=[f.__name__ for f in NEGATIVE])
def test_negative_control_is_flagged(make):
    c = make()
    r = _run(c)
    assert r.status == c.expect, f"{c.name}: expected {c.expect}, got {r.status}: {r.reason}"
    if c.expect == "failed":
        worst = max((e for e in r.exact_elements), key=lambda e: e.ratio)
        assert worst.ratio >= c.min_ratio, (
            f"{c.name}: worst exact element {worst.label} only {worst.ratio:.3g}x beyond tolerance"
        )
        assert worst.worst_index is not None
    else:
        assert r.reason, "an untested check must say why"
        assert not r.passed


@pytest.mark.parametrize("make", POSITIVE, ids=[f.__name__ for f in POSITIVE])
def test_positive_control_passes(make):
    c = make()
    r = _run(c)
    assert r.status == c.expect, f"{c.name}: expected {c.expect}, got {r.status}: {r.reason}"
    assert r.exact_elements, "a positive control must be judged at exact elements"
    assert all(e.passed for e in r.exact_elements)


def test_untested_batchnorm_leaves_running_stats_alone():
    c = [f for f in POSITIVE if f.__name__ == "train_batchnorm_orbit"][0]()
    before = c.fn.running_mean.clone()
    c.fn.train()
    r = _run(c)
    assert r.passed and "orbit batch" in r.reason
    # exact by construction: a buffer nothing wrote to
    assert torch.equal(c.fn.running_mean, before), "the check must run on a copy in train mode"
    assert c.fn.training, "the module's own mode must be restored"
