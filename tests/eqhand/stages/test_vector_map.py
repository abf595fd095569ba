"""The vector map: exact for all eight C8 elements (fibre permutation + any pixel permutation),
escnn's irrep(1) angle, declared representations, negative controls and bad input."""

from __future__ import annotations

import math

import pytest
import torch
from escnn import gspaces
from escnn import nn as enn

from eqcheck.actions import FieldTypeAction, RepAction
from eqcheck.groups import C
from eqhand.stages.vector_map import VectorMap, rho1_basis

G = C(8)
GS = gspaces.rot2dOnR2(8)
REGULAR = enn.FieldType(GS, 3 * [GS.regular_repr])
TOL = {torch.float32: 1e-5, torch.float64: 1e-12}


def R(theta: float) -> torch.Tensor:
    c, s = math.cos(theta), math.sin(theta)
    return torch.tensor([[c, -s], [s, c]], dtype=torch.float64)


def act_on_latent(g, x: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """The C8 element on the latent: escnn's fibre representation and an arbitrary pixel permutation."""
    fibre = FieldTypeAction(REGULAR, spatial=False)
    b, c, h, w = x.shape
    permuted = x.flatten(2)[..., torch.randperm(h * w, generator=generator)].reshape(b, c, h, w)
    return torch.einsum("ij,bjhw->bihw", fibre.fibre_matrix(g).to(x.dtype), permuted)


def max_error(vm: VectorMap, x: torch.Tensor, seed: int = 0) -> float:
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        y = vm(x)
        errs = []
        for g in G.elements():
            expected = y @ R(g.radians).to(x.dtype).T
            errs.append(((vm(act_on_latent(g, x, gen)) - expected).norm() / expected.norm()).item())
    return max(errs)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize(
    "kwargs", [{}, {"out_vectors": 5}, {"pool": "max"}, {"pool": "mean+max", "out_vectors": 7}, {"learnable": False}]
)
def test_exact_for_every_c8_element_and_pixel_permutation(dtype, kwargs):
    torch.manual_seed(0)
    vm = VectorMap(REGULAR, **kwargs).to(dtype)
    x = torch.randn(4, REGULAR.size, 3, 3, dtype=dtype)
    assert max_error(vm, x) < TOL[dtype]


def test_matches_escnn_transform_at_c4_elements():
    vm = VectorMap(REGULAR).double()
    x = torch.randn(2, REGULAR.size, 4, 4, dtype=torch.float64)
    field = FieldTypeAction(REGULAR)  # fibre rep + exact rot90 of the grid
    for g in G.elements():
        if field.is_exact(g):
            assert torch.allclose(vm(field(g, x)), vm(x) @ R(g.radians).T, atol=1e-12)


def test_out_rep_is_escnns_irrep1_and_acts_like_the_output():
    vm = VectorMap(REGULAR, out_vectors=4)
    assert vm.out_rep.dim == 8 and vm.in_type == REGULAR
    action = RepAction(vm.out_rep, shape=(4, 2), group=G)
    x = torch.randn(2, REGULAR.size, 2, 2, dtype=torch.float64)
    vm = vm.double()
    irrep1 = GS.fibergroup.irrep(1)
    for g in G.elements():
        assert torch.allclose(torch.as_tensor(irrep1(GS.fibergroup.element(g.index))), R(g.radians), atol=1e-12)
        gx = act_on_latent(g, x, torch.Generator().manual_seed(g.index))
        assert torch.allclose(vm(gx), action(g, vm(x)), atol=1e-12)


def test_basis_dimension_is_two_per_regular_field_and_parameters_count():
    assert [b.shape for b in rho1_basis(REGULAR)] == [(2, 2, 8)] * 3
    assert sum(p.numel() for p in VectorMap(REGULAR).parameters()) == 3 * 2
    assert sum(p.numel() for p in VectorMap(REGULAR, out_vectors=5, pool="mean+max").parameters()) == 5 * 2 * 2 * 3
    assert sum(p.numel() for p in VectorMap(REGULAR, learnable=False).parameters()) == 0


def test_negative_control_wrong_angle_fails():
    # Reading the fields with R(-theta) (a reflected basis) must be caught at non-trivial elements.
    vm = VectorMap(REGULAR).double()
    vm.basis = vm.basis * torch.tensor([1.0, -1.0], dtype=torch.float64)[None, :, None]
    assert max_error(vm, torch.randn(2, REGULAR.size, 3, 3, dtype=torch.float64)) > 0.1


def test_negative_control_position_dependent_read_fails():
    # Without the permutation-invariant pooling the output depends on the pixel order.
    class FirstPixel(VectorMap):
        def forward(self, x):
            return torch.einsum("oic,bc->boi", self.weight().to(x.dtype), x[..., 0, 0])

    vm = FirstPixel(REGULAR).double()
    assert max_error(vm, torch.randn(2, REGULAR.size, 3, 3, dtype=torch.float64)) > 0.1


def test_accepts_geometric_tensor_and_bad_input():
    vm = VectorMap(REGULAR)
    x = torch.randn(2, REGULAR.size, 2, 2)
    # exact by construction: the same operations on the same values in one process
    assert torch.equal(vm(enn.GeometricTensor(x, REGULAR)), vm(x))
    with pytest.raises(ValueError, match=r"expected a latent \(B, 24, n, n\)"):
        vm(torch.randn(2, 16, 2, 2))
    with pytest.raises(ValueError, match="GeometricTensor of type"):
        vm(enn.GeometricTensor(torch.randn(2, 16, 2, 2), enn.FieldType(GS, 2 * [GS.regular_repr])))


def test_bad_arguments():
    trivial = enn.FieldType(GS, 2 * [GS.trivial_repr])
    with pytest.raises(ValueError, match="no frequency-1 component"):
        VectorMap(trivial)
    irrep1 = enn.FieldType(GS, [GS.irrep(1)])
    with pytest.raises(ValueError, match="permutation"):
        VectorMap(irrep1, pool="max")
    assert VectorMap(irrep1)(torch.randn(1, 2, 2, 2)).shape == (1, 1, 2)
    with pytest.raises(ValueError, match="pool"):
        VectorMap(REGULAR, pool="median")
    with pytest.raises(ValueError, match="learnable=False"):
        VectorMap(REGULAR, out_vectors=3, learnable=False)
    with pytest.raises(TypeError, match="FieldType"):
        VectorMap(24)


def test_basis_stays_float64_through_float_casts():
    vm = VectorMap(REGULAR).float().double()
    assert vm.basis.dtype == torch.float64
    assert max_error(vm, torch.randn(2, REGULAR.size, 2, 2, dtype=torch.float64)) < 1e-12
