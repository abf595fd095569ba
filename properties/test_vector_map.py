"""Vector map: C8 regular fields on the latent grid (the group C8 x| Z_{n^2}) -> SO(2) vectors.

``VM(pi . rho_reg(g) f) == VM(f) R(theta_g)^T`` for every C8 element ``g`` (45-degree ones included)
and every pixel permutation ``pi``: exact, because the latent action is a permutation of fibre
channels and of pixels, and no interpolation is involved.
"""

from __future__ import annotations

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

import eqcheck
from eqcheck import C, FieldTypeAction, RepAction
from eqcheck.actions import Action
from eqcheck.strategies import field_tensors

pytestmark = pytest.mark.equivariance

C8 = C(8)


class LatentAction(Action):
    """``C8 x| S_{n^2}`` on latent tensors ``(B, C, n, n)``: the fibre representation of ``g``
    followed by a fixed pixel permutation ``pi`` (``pi`` = None: the fibre part only)."""

    def __init__(self, field_type, perm: torch.Tensor | None):
        super().__init__(C8)
        self.fibre = FieldTypeAction(field_type)
        self.perm = perm
        self.name = f"fibre x pixel permutation ({'identity' if perm is None else 'random'})"

    def apply(self, g, x):
        m = self.fibre.fibre_matrix(g).to(x)
        y = torch.einsum("ij,bjhw->bihw", m, x)
        if self.perm is not None:
            b, c, h, w = y.shape
            y = y.reshape(b, c, h * w)[..., self.perm].reshape(b, c, h, w)
        return y

    def validate(self, x):
        self.fibre.validate(x)


@pytest.fixture(scope="module")
def vector_map(emlp_model):
    return emlp_model.vector_map


def out_action(vm):
    return RepAction(vm.out_rep, shape=(vm.out_vectors, 2), group=C8)


@given(data=st.data(), n=st.sampled_from([1, 2, 3, 4, 7]))
def test_vector_map_exact_for_every_c8_element_and_pixel_permutation(vector_map, data, n):
    """All eight elements in every example (drawing one would leave the odd multiples of 45
    degrees, where C4-exact defects show, to chance)."""
    z = data.draw(field_tensors(vector_map.in_type, size=n, batch_size=2))
    perm = torch.randperm(n * n, generator=torch.Generator().manual_seed(data.draw(st.integers(0, 2**16))))
    eqcheck.assert_equivariant(
        vector_map, z, LatentAction(vector_map.in_type, perm), out_action(vector_map), elements=list(C8.elements()),
        model="EMLP", stage="vector map", name="vector map: C8 x| Z_{n^2} -> rho_1",
    )


def test_vector_map_float64_is_rounding(vector_map):
    z = torch.randn(2, vector_map.in_type.size, 3, 3, generator=torch.Generator().manual_seed(0))
    p = eqcheck.compare_precision(vector_map, z, LatentAction(vector_map.in_type, None), out_action(vector_map))
    assert p.verdict == "rounding", p


@pytest.mark.parametrize("frequency, expected", [(1, "passed"), (2, "failed"), (-1, "failed"), (5, "failed"), (9, "passed")])
def test_hand_written_reading_at_frequency(vector_map, frequency, expected):
    """Reading each pooled regular field at frequency 1 (``sum_j p_j (cos, sin)(2 pi j / 8)``) is
    equivariant to rho_1; frequency 2 or -1 (the wrong rotation sense) is not, and the check must
    say so at the same elements where frequency 1 passes (positive and negative control together).
    Frequency 5 is right at the quarter turns and wrong only at the odd multiples of 45 degrees;
    frequency 9 is frequency 1 on C8 (an equivalent reading, so it passes)."""
    fields = vector_map.in_type.size // 8

    def read(z):
        b, c, h, w = z.shape
        p = z.reshape(b, c // 8, 8, h * w).mean(-1)
        ang = torch.arange(8, dtype=z.dtype) * (2 * torch.pi * frequency / 8)
        return torch.stack([(p * ang.cos()).sum(-1), (p * ang.sin()).sum(-1)], dim=-1)

    z = torch.randn(1, vector_map.in_type.size, 3, 3, generator=torch.Generator().manual_seed(1))
    r = eqcheck.check_equivariance(
        read, z, LatentAction(vector_map.in_type, None), RepAction(fields * eqcheck.irrep(C8, 1), shape=(fields, 2)),
        record=False,
    )
    assert r.status == expected, eqcheck.format_result(r)
    if expected == "failed":
        assert max(e.rel_max for e in r.elements) > 0.1
