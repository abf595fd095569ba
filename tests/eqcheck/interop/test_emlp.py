"""emlp-declared modules: rep_in / rep_out read, the input drawn, the check made with no arguments."""

import pytest
import torch

emlp = pytest.importorskip("emlp")
import emlp.groups as eg  # noqa: E402
from emlp.reps import V  # noqa: E402

import eqcheck  # noqa: E402
from eqcheck.interop.emlp import module_reps  # noqa: E402


class Rotate(torch.nn.Module):
    """``v -> 2 v`` declared ``V -> V`` of emlp's SO(3), as ``emlp.nn.pytorch.EMLP`` declares."""

    def __init__(self, broken: bool = False):
        super().__init__()
        self.rep_in, self.rep_out = V(eg.SO(3)), V(eg.SO(3))
        self.broken = broken

    def forward(self, v):
        return 2 * v + (v[..., :1] if self.broken else 0)


def test_emlp_reps_are_read_and_checked_without_arguments():
    assert module_reps(Rotate()) is not None and module_reps(torch.nn.Linear(3, 3)) is None
    assert eqcheck.check_equivariance(Rotate(), record=False).passed
    bad = eqcheck.check_equivariance(Rotate(broken=True), record=False)
    assert bad.status == "failed" and bad.group == "SO(3)"
    assert bad.worst.rel_max > 0.1 and bad.blame == "leaf"
