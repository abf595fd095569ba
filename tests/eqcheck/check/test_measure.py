"""eqcheck.check.measure: the worst entry's multi-index without torch.unravel_index (no sympy)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from eqcheck.check.measure import measure_error, unravel
from eqcheck.check.tolerance import tolerance_for

pytestmark = pytest.mark.eqcheck_no_record


@pytest.mark.parametrize("shape", [(1,), (7,), (3, 4), (2, 1, 5), (4, 3, 2, 6), (1, 1, 1)])
def test_unravel_matches_numpy_at_every_entry(shape):
    size = int(np.prod(shape))
    for flat in range(size):
        assert unravel(flat, shape) == [int(i) for i in np.unravel_index(flat, shape)]


def test_unravel_of_a_scalar_is_empty():
    assert unravel(0, ()) == []


def test_worst_index_points_at_the_largest_difference():
    b = torch.zeros(2, 3, 4)
    a = b.clone()
    a[1, 2, 0] = 5.0
    a[0, 1, 3] = 1.0
    m = measure_error(a, b + 1.0, "float32", tolerance_for("float32", True))
    # |a - b| is 1 everywhere except 4 at [1, 2, 0] and 0 at [0, 1, 3]
    assert m.worst_index == [1, 2, 0]


def test_a_check_imports_no_sympy():
    """A fresh interpreter: importing eqcheck and running a check (passing and failing, the worst
    index measured) leaves sympy out of sys.modules (torch.unravel_index imported it: ~480 modules)."""
    probe = textwrap.dedent("""
        import sys
        import torch, eqcheck
        rot = eqcheck.ImageRotation(eqcheck.C(4))
        x = torch.rand(2, 1, 9, 9, generator=torch.Generator().manual_seed(0))
        good = eqcheck.check_equivariance(torch.nn.Identity(), x, rot, rot)
        bad = eqcheck.check_equivariance(torch.nn.Conv2d(1, 1, 3, padding=1), x, rot, rot)
        assert bad.worst is not None and bad.worst.worst_index, bad
        print(good.status, bad.status, sorted(m for m in sys.modules if m.split('.')[0] in ('sympy', 'mpmath')))
    """)
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["passed", "failed", "[]"], out.stdout
