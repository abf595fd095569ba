"""What a check costs: checks per second for a C8 conv stack (escnn) on a 65x65 image.

Run with ``make bench`` or
``.venv/bin/python -m pytest benchmarks/test_bench_check.py --benchmark-enable --benchmark-only``.
One check = ``check_equivariance`` over the given elements: the reference forward pass, one forward
pass per element, both actions, and the error figures. The forward-only benchmark is the floor.
"""

from __future__ import annotations

import pytest
import torch

from eqcheck import C, check_equivariance, compare_precision


@pytest.fixture(scope="module")
def stack():
    from escnn import gspaces
    from escnn import nn as enn

    gs = gspaces.rot2dOnR2(8)
    t_in = enn.FieldType(gs, [gs.trivial_repr])
    t_reg = enn.FieldType(gs, 4 * [gs.regular_repr])
    torch.manual_seed(0)
    net = enn.SequentialModule(
        enn.R2Conv(t_in, t_reg, 5, padding=2),
        enn.ReLU(t_reg),
        enn.R2Conv(t_reg, t_reg, 5, padding=2),
        enn.ReLU(t_reg),
        enn.R2Conv(t_reg, t_reg, 5, padding=2),
        enn.ReLU(t_reg),
        enn.GroupPooling(t_reg),
    ).eval()
    x = torch.rand(1, 1, 65, 65, generator=torch.Generator().manual_seed(0))
    return net, x


def _per_second(benchmark, elements):
    mean = benchmark.stats.stats.mean
    benchmark.extra_info["checks_per_second"] = 1.0 / mean
    benchmark.extra_info["elements_per_second"] = elements / mean
    benchmark.extra_info["threads"] = torch.get_num_threads()


def test_forward_only(benchmark, stack):
    net, x = stack
    from escnn import nn as enn

    gx = enn.GeometricTensor(x, net.in_type)
    with torch.no_grad():
        benchmark(net, gx)


def test_check_all_c8_elements(benchmark, stack):
    net, x = stack
    r = benchmark(check_equivariance, net, x, record=False)
    assert len(r.elements) == 8 and all(e.passed for e in r.exact_elements)
    _per_second(benchmark, 8)


def test_check_exact_elements(benchmark, stack):
    net, x = stack
    r = benchmark(check_equivariance, net, x, elements=[0, 2, 4, 6], record=False)
    assert r.passed
    _per_second(benchmark, 4)


def test_precision_verdict(benchmark, stack):
    net, x = stack
    p = benchmark(compare_precision, net, x, elements=[C(8).element(index=2)])
    assert p.verdict == "rounding"
    _per_second(benchmark, 2)
