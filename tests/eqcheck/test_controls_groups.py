"""Controls for every new group, in float32 and float64: negative controls fail at an exact element
by at least 100x the tolerance; positive controls (e3nn's and escnn's own layers, layers
equivariant by construction) pass at every exact element."""

from __future__ import annotations

import pytest
import torch

from controls_groups import NEGATIVE, POSITIVE
from eqcheck import check_equivariance

DTYPES = [torch.float32, torch.float64]


def _params(table):
    out = []
    for cid, make, group, slow in table:
        for dt in DTYPES:
            marks = [pytest.mark.slow] if slow else []
            out.append(pytest.param(make, dt, id=f"{cid}-{str(dt)[6:]}", marks=marks))
    return out


def _run(c):
    return check_equivariance(c.fn, c.inputs, c.in_action, c.out_action, c.elements, name=c.name,
                              stage="negative control" if c.expect != "passed" else "positive control",
                              expected=c.expect, **c.kwargs)


@pytest.mark.parametrize("make, dtype", _params(NEGATIVE))
def test_negative_control_fails_by_100x(make, dtype):
    c = make(dtype)
    r = _run(c)
    assert r.status == "failed", f"{c.name}: expected failed, got {r.status}: {r.reason}"
    worst = max(r.exact_elements, key=lambda e: e.ratio)
    assert worst.ratio >= c.min_ratio, f"{c.name}: worst exact element {worst.label} only {worst.ratio:.3g}x the tolerance"
    print(f"MARGIN {c.name}: {worst.ratio:.3g}x at {worst.label}")


@pytest.mark.parametrize("make, dtype", _params(POSITIVE))
def test_positive_control_passes(make, dtype):
    c = make(dtype)
    r = _run(c)
    assert r.status == "passed", f"{c.name}: expected passed, got {r.status}: {r.reason}"
    assert r.exact_elements and all(e.passed for e in r.exact_elements)
    worst = max(r.exact_elements, key=lambda e: e.ratio)
    print(f"POSITIVE {c.name}: worst {worst.ratio:.3g}x allowed over {len(r.exact_elements)} exact elements")


def test_every_new_group_has_both_controls_in_the_default_run():
    neg = {g for _, _, g, slow in NEGATIVE if not slow}
    pos = {g for _, _, g, slow in POSITIVE if not slow}
    for group in ("O(3)", "E(3)", "E(2)", "S5", "SO(3) x S5", "E(3) x S5", "D4", "O(2)", "Octahedral", "SO(3) voxels"):
        assert group in neg and group in pos, group
