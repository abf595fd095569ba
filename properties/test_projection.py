"""3D projection: SO(2) rho_1 vectors -> 3D points (x, y from rho_1, z from rho_0).

``P(v R(theta)^T) == P(v) Rz(theta)^T`` for every theta in SO(2) (math frame): exact up to
rounding, because every layer is a torch-native EMLP layer whose weights lie in the equivariant
basis emlp solves.
"""

from __future__ import annotations

import copy

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

import eqcheck
from eqcheck import SO2, PointsRotation, RepAction
from eqcheck.strategies import generic_elements, with_special_examples

pytestmark = pytest.mark.equivariance

G = SO2()


@pytest.fixture(scope="module")
def projection(emlp_model):
    return emlp_model.projection


def actions(p):
    return RepAction(p.in_rep, shape=(p.in_vectors, 2)), PointsRotation(G)



@with_special_examples(G, seed=0, batch=1)
@given(g=generic_elements(G), seed=st.integers(0, 2**16), batch=st.integers(1, 3))
def test_projection_commutes_with_so2(projection, g, seed, batch):
    """Generic angles in every example (a component-wise defect commutes with the quarter turns);
    the identity and the quarter turns as @example."""
    v = torch.randn(batch, projection.in_vectors, 2, generator=torch.Generator().manual_seed(seed))
    a_in, a_out = actions(projection)
    eqcheck.assert_equivariant(projection, v, a_in, a_out, elements=[g], model="EMLP", stage="3D projection",
                               name="3D projection: rho_1 -> rho_1 + rho_0")


def test_projection_z_is_invariant(projection):
    """The third coordinate comes from rho_0: invariant under every rotation."""
    v = torch.randn(2, projection.in_vectors, 2, generator=torch.Generator().manual_seed(0))
    a_in, _ = actions(projection)
    with torch.no_grad():
        z = projection(v)[..., 2]
        for g in G.sample(4, generator=1):
            torch.testing.assert_close(projection(a_in(g, v))[..., 2], z, atol=1e-5, rtol=1e-4)


def test_projection_rounding_not_breakage(projection):
    v = torch.randn(2, projection.in_vectors, 2, generator=torch.Generator().manual_seed(2))
    a_in, a_out = actions(projection)
    p = eqcheck.compare_precision(projection, v, a_in, a_out)
    assert p.verdict == "rounding", p


def test_negative_control_perturbed_weights_fail(projection):
    """A fixed unconstrained linear map mixed into the input (outside the equivariant basis)
    breaks the identity, and the check must see it."""
    broken = copy.deepcopy(projection)
    v = torch.randn(2, projection.in_vectors, 2, generator=torch.Generator().manual_seed(3))
    a_in, a_out = actions(projection)

    class Perturbed(torch.nn.Module):
        """The projection with a fixed non-equivariant linear map added to its input."""

        def __init__(self, inner):
            super().__init__()
            self.inner = inner
            g = torch.Generator().manual_seed(4)
            self.w = torch.randn(inner.in_vectors * 2, inner.in_vectors * 2, generator=g) * 0.5

        def forward(self, x):
            b = x.shape[0]
            return self.inner(x + (x.reshape(b, -1) @ self.w).reshape(x.shape))

    r = eqcheck.check_equivariance(Perturbed(broken), v, a_in, a_out, record=False)
    assert r.status == "failed" and max(e.rel_max for e in r.elements) > 1e-2, eqcheck.format_result(r)


def test_negative_control_scalar_following_x_fails(projection):
    """A "scalar" z that follows the x axis (``z + 0.5 x``): invariant at the identity only, so the
    check at generic angles must fail it (the z-invariance test above sees the same)."""

    def leaky(v):
        p = projection(v)
        return torch.cat([p[..., :2], p[..., 2:] + 0.5 * p[..., :1]], dim=-1)

    v = torch.randn(2, projection.in_vectors, 2, generator=torch.Generator().manual_seed(5))
    a_in, a_out = actions(projection)
    r = eqcheck.check_equivariance(leaky, v, a_in, a_out, elements=G.sample(3, generator=6), record=False)
    assert r.status == "failed" and min(e.rel_max for e in r.elements) > 1e-2, eqcheck.format_result(r)
