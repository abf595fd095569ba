"""What an O(3) check of an e3nn-sized model costs next to e3nn's own ``assert_equivariant``.

The model: ``o3.Linear -> nn.Gate -> o3.FullyConnectedTensorProduct`` (self-interaction) on
``16x0e + 8x1o + 4x2e`` node features, 256 nodes, float32. e3nn's
``e3nn.util.test.assert_equivariant`` checks one random rotation with and without the inversion:
two group elements. eqcheck checks the same two elements (``check_equivariance`` with
``RepAction`` of the Irreps on both sides): its reference pass, one pass per element, both
actions and the error figures, and the verdict.

Goal (issue 10): eqcheck's check costs at most 3x e3nn's for the same number of elements. The
two sides are timed interleaved in one process (``ROUNDS`` alternations, best of each), with the
threads pinned by ``conftest.py``; the ratio is recorded in the bench record and asserted here,
never in ``make verify``.
"""

from __future__ import annotations

import time

import pytest
import torch

from eqcheck import check_equivariance
from eqcheck.actions import RepAction
from eqcheck.groups import O3

e3nn = pytest.importorskip("e3nn")

GOAL = 3.0
ROUNDS = 15
NODES = 256


@pytest.fixture(scope="module")
def model():
    from e3nn import nn as enn
    from e3nn import o3

    class Block(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.irreps_in = o3.Irreps("16x0e + 8x1o + 4x2e")
            self.lin = o3.Linear(self.irreps_in, "16x0e + 8x0e + 8x1o")
            self.gate = enn.Gate("16x0e", [torch.nn.functional.silu], "8x0e", [torch.sigmoid], "8x1o")
            self.tp = o3.FullyConnectedTensorProduct(self.gate.irreps_out, self.gate.irreps_out, "8x0e + 4x1o + 2x2e")
            self.irreps_out = self.tp.irreps_out

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            y = self.gate(self.lin(x))
            return self.tp(y, y)

    torch.manual_seed(0)
    m = Block().eval()
    x = torch.randn(NODES, m.irreps_in.dim, generator=torch.Generator().manual_seed(1))
    g = O3().sample(1, generator=2)[0]
    elements = [O3().element(quaternion=g.quaternion), O3().element(quaternion=g.quaternion, parity=-1)]
    return m, x, elements


def _e3nn_check(m, x):
    from e3nn.util.test import assert_equivariant

    return assert_equivariant(m, args_in=[x], irreps_in=[m.irreps_in], irreps_out=[m.irreps_out])


def _eqcheck_check(m, x, elements, ain, aout):
    r = check_equivariance(m, x, ain, aout, elements=elements, record=False)
    assert r.passed, r.reason
    return r


def test_e3nn_assert_equivariant(benchmark, model):
    m, x, _ = model
    errors = benchmark.pedantic(_e3nn_check, (m, x), rounds=ROUNDS, iterations=1, warmup_rounds=2)
    assert len(errors) == 2  # (parity 0, no translation), (parity 1, no translation): two elements


def test_eqcheck_check(benchmark, model):
    m, x, elements = model
    ain, aout = RepAction(m.irreps_in), RepAction(m.irreps_out)
    r = benchmark.pedantic(_eqcheck_check, (m, x, elements, ain, aout), rounds=ROUNDS, iterations=1, warmup_rounds=2)
    assert len(r.elements) == 2


def _fresh_elements(seed: int) -> list:
    g = O3().sample(1, generator=seed)[0]
    return [O3().element(quaternion=g.quaternion), O3().element(quaternion=g.quaternion, parity=-1)]


def test_ratio_to_e3nn(model, bench_record):
    """Interleaved timing of both sides (best of ``ROUNDS``): eqcheck / e3nn <= 3. Like e3nn, which
    draws a new rotation per call, eqcheck gets new elements and new actions every round (no
    cached representation matrices: the Wigner-D evaluation is inside the timing)."""
    m, x, _ = model
    for k in range(2):
        _e3nn_check(m, x)
        _eqcheck_check(m, x, _fresh_elements(100 + k), RepAction(m.irreps_in), RepAction(m.irreps_out))
    best = {"e3nn": float("inf"), "eqcheck": float("inf")}
    for k in range(ROUNDS):
        t0 = time.perf_counter()
        _e3nn_check(m, x)
        t1 = time.perf_counter()
        _eqcheck_check(m, x, _fresh_elements(k), RepAction(m.irreps_in), RepAction(m.irreps_out))
        t2 = time.perf_counter()
        best["e3nn"] = min(best["e3nn"], t1 - t0)
        best["eqcheck"] = min(best["eqcheck"], t2 - t1)
    ratio = best["eqcheck"] / best["e3nn"]
    bench_record.add("e3nn", "check_vs_assert_equivariant", {
        "model": "o3.Linear -> Gate -> FullyConnectedTensorProduct, 16x0e+8x1o+4x2e, 256 nodes, float32",
        "elements": 2, "e3nn_best_s": best["e3nn"], "eqcheck_best_s": best["eqcheck"], "ratio": ratio,
        "rounds": ROUNDS, "threads": torch.get_num_threads(), "cold_caches": True})
    met = bench_record.target("eqcheck check / e3nn assert_equivariant (same elements)", ratio, GOAL,
                              higher_is_better=False)
    print(f"\ne3nn assert_equivariant {best['e3nn'] * 1e3:.2f} ms, eqcheck check {best['eqcheck'] * 1e3:.2f} ms, "
          f"ratio {ratio:.2f} (goal <= {GOAL})")
    assert met, f"eqcheck's check costs {ratio:.2f}x e3nn's assert_equivariant (goal <= {GOAL})"
