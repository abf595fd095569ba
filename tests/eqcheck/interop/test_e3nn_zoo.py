"""e3nn's own modules checked with no declaration, beside e3nn's assert_equivariant (zoo_e3nn.py).

Every verdict must be right: each module passes; its parity twin fails at improper elements only
(every element that fails includes the inversion, every rotation passes); its rotation twin fails
at some rotation and passes at the inversion alone. e3nn's own check must agree. The fast test
covers a handful in float32; the thorough one every module, in float32 and float64 (built under
that default dtype).
"""

import pytest
import torch

pytest.importorskip("e3nn")

from . import zoo_e3nn as zoo  # noqa: E402

FAST = ("o3.Linear", "o3.FullyConnectedTensorProduct", "o3.SphericalHarmonics", "o3.Norm", "nn.Gate")


def _entry(name):
    return next(e for e in zoo.entries() if e.name == name)


def _assert_right(entry, dtype):
    import eqcheck

    m = zoo.build(entry, dtype)
    with zoo.default_dtype(dtype):
        r = eqcheck.check_equivariance(m, record=False)
        assert r.status == "passed", (entry.name, eqcheck.format_result(r))
        assert any(g.parity < 0 for g in r.group_elements) and any(g.parity > 0 for g in r.group_elements)
        p = eqcheck.check_equivariance(zoo.build(entry, dtype, "parity twin"), record=False)
        failing = [g for g, e in zip(p.group_elements, p.elements) if e.status != "passed"]
        assert p.status == "failed" and failing, entry.name
        assert all(g.parity < 0 for g in failing), f"{entry.name}: a rotation failed the parity twin"
        assert "inversion" in p.worst.label
        q = eqcheck.check_equivariance(zoo.build(entry, dtype, "rotation twin"), record=False)
        by = dict(zip(q.group_elements, q.elements))
        assert q.status == "failed", entry.name
        assert any(g.parity > 0 and e.status == "failed" for g, e in by.items())
        assert all(e.status == "passed" for g, e in by.items() if g.is_identity or g == eqcheck.O3().inversion())


def _assert_agrees(entry, dtype):
    for kind in zoo.KINDS:
        row = zoo.compare(entry, dtype, kind, timed=False)
        assert row["e3nn"] == row["eqcheck"], row


@pytest.mark.parametrize("name", FAST)
def test_modules_and_twins_float32(name):
    _assert_right(_entry(name), torch.float32)
    _assert_agrees(_entry(name), torch.float32)


@pytest.mark.slow
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64], ids=["float32", "float64"])
def test_the_whole_zoo(dtype):
    for entry in zoo.entries():
        _assert_right(entry, dtype)
        _assert_agrees(entry, dtype)
