"""escnn's module kinds checked with no declaration, beside escnn's check_equivariance (zoo_escnn.py).

Every verdict must be right: each module passes (on a 17^2 / 9^3 grid, exact quarter turns and cube
symmetries, interpolated other angles with their own tolerance); its parity twin fails at the
reflections only and its rotation twin at some rotation, never at the identity. escnn's own check is
recorded beside it in the zoo table (scripts/zoo_table.py); it is not asserted here: it needs
scikit-image for convolutions and fails correct C8 and stride-2 stacks (its 10x10 even grid).
"""

import pytest

pytest.importorskip("escnn")

from . import zoo_escnn as zoo  # noqa: E402

FAST = (("R2Conv", "D4"), ("ReLU", "D4"), ("GroupPooling", "D4"), ("SequentialModule", "D4"))


def _entry(name, space):
    return next(e for e in zoo.entries() if e.name == name and e.space == space)


def _reflects(g):
    return g.parity < 0  # a mirror (2D) or the inversion times a rotation (3D)


def _assert_right(entry):
    import eqcheck

    r = eqcheck.check_equivariance(zoo.build(entry), record=False)
    assert r.status == "passed", (entry.name, entry.space, eqcheck.format_result(r))
    q = eqcheck.check_equivariance(zoo.build(entry, "rotation twin"), record=False)
    assert q.status == "failed"
    assert any(e.status == "failed" and not _reflects(g) for g, e in zip(q.group_elements, q.elements))
    assert all(e.status == "passed" for g, e in zip(q.group_elements, q.elements) if g.is_identity)
    if entry.reflections:
        p = eqcheck.check_equivariance(zoo.build(entry, "parity twin"), record=False)
        failing = [g for g, e in zip(p.group_elements, p.elements) if e.status != "passed"]
        assert p.status == "failed" and failing
        assert all(_reflects(g) for g in failing), f"{entry.name}: a rotation failed the parity twin"


@pytest.mark.parametrize("name, space", FAST)
def test_module_kinds_and_twins(name, space):
    _assert_right(_entry(name, space))


@pytest.mark.slow
def test_the_whole_zoo():
    for entry in zoo.entries():
        _assert_right(entry)
