"""FieldTypeAction: equals escnn's GeometricTensor.transform at multiples of 90 degrees."""

import pytest
import torch

escnn = pytest.importorskip("escnn")
from escnn import gspaces, nn  # noqa: E402

from eqcheck.actions import FieldTypeAction  # noqa: E402
from eqcheck.actions.fields import describe_field_type  # noqa: E402
from eqcheck.errors import InvalidArgument, ShapeMismatch  # noqa: E402
from eqcheck.groups import O2, SO2, SO3, C, D, Octahedral  # noqa: E402


def field_types(N):
    gs = gspaces.rot2dOnR2(N)
    return {
        "regular": nn.FieldType(gs, 2 * [gs.regular_repr]),
        "trivial": nn.FieldType(gs, 3 * [gs.trivial_repr]),
        "irrep1": nn.FieldType(gs, 2 * [gs.irrep(1)]),
        "mixed": nn.FieldType(gs, [gs.regular_repr, gs.irrep(1), gs.trivial_repr, gs.irrep(N // 2)]),
    }


@pytest.mark.parametrize("N", [4, 8])
@pytest.mark.parametrize("kind", ["regular", "trivial", "irrep1", "mixed"])
@pytest.mark.parametrize("S", [7, 8])
def test_matches_escnn_transform(N, kind, S):
    ft = field_types(N)[kind]
    act = FieldTypeAction(ft)
    x = torch.randn(2, ft.size, S, S, generator=torch.Generator().manual_seed(N * S), dtype=torch.float64)
    for g in act.exact_elements():
        theirs = nn.GeometricTensor(x, ft).transform(act.escnn_element(g)).tensor
        assert (act(g, x) - theirs).abs().max() < 1e-12, g.label
        y32 = act(g, x.float())
        assert y32.dtype == torch.float32 and (y32 - theirs.float()).abs().max() < 1e-5
    assert len(act.exact_elements()) == 4


def test_comparison_detects_the_wrong_direction():
    """Negative control: acting with g^-1 instead of g disagrees with escnn (regular fields, 90 deg)."""
    ft = field_types(8)["regular"]
    act = FieldTypeAction(ft)
    g = C(8).element(index=2)
    x = torch.randn(1, ft.size, 7, 7, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    theirs = nn.GeometricTensor(x, ft).transform(act.escnn_element(g)).tensor
    assert (act(g.inverse(), x) - theirs).abs().max() > 0.5


def test_no_spatial_axes_and_geometric_tensors():
    ft = field_types(8)["mixed"]
    act = FieldTypeAction(ft)
    g = C(8).element(index=3)
    x = torch.randn(5, ft.size, dtype=torch.float64)
    rho = torch.as_tensor(ft.representation(act.escnn_element(g)), dtype=torch.float64)
    assert torch.allclose(act(g, x), x @ rho.T, atol=1e-12)
    assert act.is_exact(g) is False and FieldTypeAction(ft, spatial=False).is_exact(g)
    assert FieldTypeAction(ft, spatial=False).always_exact
    gt = nn.GeometricTensor(torch.randn(1, ft.size, 5, 5), ft)
    out = act(C(8).element(index=2), gt)
    assert isinstance(out, nn.GeometricTensor) and out.type == ft
    assert torch.allclose(out.tensor, gt.transform(act.escnn_element(C(8).element(index=2))).tensor, atol=1e-6)


def test_so2_gspace():
    gs = gspaces.rot2dOnR2(-1, maximum_frequency=2)
    ft = nn.FieldType(gs, [gs.irrep(1), gs.trivial_repr, gs.irrep(2)])
    act = FieldTypeAction(ft)
    assert act.group == SO2()
    x = torch.randn(1, ft.size, 6, 6, dtype=torch.float64)
    g = SO2().element(degrees=90)
    theirs = nn.GeometricTensor(x, ft).transform(act.escnn_element(g)).tensor
    assert (act(g, x) - theirs).abs().max() < 1e-12
    assert act(C(4).element(index=1), x).shape == x.shape  # C4 elements embed


def test_escnn_conv_is_equivariant_under_the_action_and_a_plain_conv_is_not():
    """Sanity of the action on a real model: escnn R2Conv commutes with it at 90 degrees."""
    gs = gspaces.rot2dOnR2(4)
    fin, fout = nn.FieldType(gs, [gs.trivial_repr]), nn.FieldType(gs, [gs.regular_repr])
    torch.manual_seed(0)
    conv = nn.R2Conv(fin, fout, kernel_size=3, padding=1).eval()
    plain = torch.nn.Conv2d(1, 4, 3, padding=1).eval()
    ain, aout = FieldTypeAction(fin), FieldTypeAction(fout)
    x = torch.randn(1, 1, 9, 9)
    g = C(4).element(index=1)
    with torch.no_grad():
        f = lambda t: conv(nn.GeometricTensor(t, fin)).tensor  # noqa: E731
        err = (f(ain(g, x)) - aout(g, f(x))).abs().max() / f(x).abs().max()
        err_plain = (plain(ain(g, x)) - aout(g, plain(x))).abs().max() / plain(x).abs().max()
    assert err < 1e-5 and err_plain > 0.1


def test_channel_count_message():
    gs = gspaces.rot2dOnR2(8)
    act = FieldTypeAction(nn.FieldType(gs, 4 * [gs.regular_repr]))
    with pytest.raises(ShapeMismatch, match=r"expected 32 channels = 4 regular fields of C8 \(dim 8\), got 31"):
        act(C(8).element(index=2), torch.zeros(1, 31, 5, 5))
    mixed = nn.FieldType(gs, [gs.regular_repr, gs.regular_repr, gs.irrep(1)])
    assert describe_field_type(mixed) == "2 regular (dim 8) + 1 irrep_1 (dim 2) fields of C8"
    with pytest.raises(ShapeMismatch, match=r"expected a tensor of shape \(B, C\) or \(B, C, H, W\)"):
        act.validate(torch.zeros(32, 5, 5))
    with pytest.raises(ShapeMismatch, match="square image"):
        act.validate(torch.zeros(1, 32, 5, 6))
    with pytest.raises(ShapeMismatch, match="this action is for"):
        act.validate(nn.GeometricTensor(torch.zeros(1, 8, 3, 3), nn.FieldType(gs, [gs.regular_repr])))
    with pytest.raises(ShapeMismatch, match=r"\(B, C, H, W\), got shape \(1, 32\)"):
        FieldTypeAction(nn.FieldType(gs, 4 * [gs.regular_repr]), spatial=True).validate(torch.zeros(1, 32))
    with pytest.raises(InvalidArgument, match="expects an escnn.nn.FieldType"):
        FieldTypeAction(gs.regular_repr)
    with pytest.raises(InvalidArgument, match="no group for the continuous escnn group"):
        cyl = gspaces.rot2dOnR3()
        FieldTypeAction(nn.FieldType(cyl, [cyl.trivial_repr]))


@pytest.mark.parametrize("N", [4, 8])
@pytest.mark.parametrize("S", [7, 8])
def test_dihedral_fields_match_escnn_transform(N, S):
    gs = gspaces.flipRot2dOnR2(N)
    ft = nn.FieldType(gs, [gs.regular_repr, gs.irrep(1, 1), gs.trivial_repr, gs.quotient_repr((None, N // 2))]
                      if N == 4 else [gs.regular_repr, gs.irrep(1, 2), gs.irrep(1, 0)])
    act = FieldTypeAction(ft)
    assert act.group == D(N) and len(act.exact_elements()) == 8
    x = torch.randn(2, ft.size, S, S, generator=torch.Generator().manual_seed(N + S), dtype=torch.float64)
    for g in act.exact_elements():
        theirs = nn.GeometricTensor(x, ft).transform(act.escnn_element(g)).tensor
        assert (act(g, x) - theirs).abs().max() < 1e-12, g.label
    # the escnn element of a reflection is a reflection, with escnn's (flip, rotation) pair
    assert act.escnn_element(D(N).element(index=1, flip=True)).value == (1, 1)


def test_o2_fields_match_escnn_transform():
    gs = gspaces.flipRot2dOnR2(-1, maximum_frequency=2)
    ft = nn.FieldType(gs, [gs.irrep(1, 1), gs.irrep(1, 0), gs.irrep(1, 2)])
    act = FieldTypeAction(ft)
    assert act.group == O2()
    x = torch.randn(1, ft.size, 6, 6, dtype=torch.float64)
    for g in [O2().element(degrees=90, flip=True), O2().element(degrees=180), O2().element(degrees=270, flip=True)]:
        theirs = nn.GeometricTensor(x, ft).transform(act.escnn_element(g)).tensor
        assert (act(g, x) - theirs).abs().max() < 1e-12, g.label


@pytest.mark.parametrize("make", ["octaOnR3", "fullOctaOnR3"])
def test_3d_fields_match_escnn_transform(make):
    gs = getattr(gspaces, make)()
    extra = [gs.regular_repr] if make == "octaOnR3" else []  # 48 channels x 48 elements: too slow for verify
    ft = nn.FieldType(gs, [gs.trivial_repr, gs.basespace_action] + extra)
    act = FieldTypeAction(ft)
    assert act.group == (Octahedral() if make == "octaOnR3" else Octahedral(reflections=True))
    x = torch.randn(1, ft.size, 5, 5, 5, dtype=torch.float64)
    for g in act.exact_elements():
        theirs = nn.GeometricTensor(x, ft).transform(act.escnn_element(g)).tensor
        assert (act(g, x) - theirs).abs().max() < 1e-12, g.label
    assert len(act.exact_elements()) == act.group.order


def test_so3_fields_on_voxels():
    gs = gspaces.rot3dOnR3(maximum_frequency=1)
    ft = nn.FieldType(gs, [gs.irrep(1), gs.trivial_repr])
    act = FieldTypeAction(ft)
    assert act.group == SO3()
    x = torch.randn(1, ft.size, 5, 5, 5, dtype=torch.float64)
    g = SO3().element(degrees=90, axis=(0, 1, 0))
    theirs = nn.GeometricTensor(x, ft).transform(act.escnn_element(g)).tensor
    assert act.is_exact(g) and (act(g, x) - theirs).abs().max() < 1e-12
    assert not act.is_exact(SO3().element(degrees=30, axis=(1, 1, 0)))


def test_icosahedral_voxels_exact_where_the_cube_agrees():
    """icoOnR3: a MatrixGroup of escnn's own 60 matrices; the 12 that are cube symmetries are exact."""
    gs = gspaces.icoOnR3()
    ft = nn.FieldType(gs, [gs.trivial_repr, gs.basespace_action])
    act = FieldTypeAction(ft)
    assert act.group.order == 60 and len(act.exact_elements()) == 12
    x = torch.randn(1, ft.size, 5, 5, 5, dtype=torch.float64)
    for g in act.exact_elements():
        theirs = nn.GeometricTensor(x, ft).transform(act.escnn_element(g)).tensor
        assert (act(g, x) - theirs).abs().max() < 1e-12, g.label


def test_mirror_only_gspace_and_unsupported_axes():
    gs = gspaces.flip2dOnR2()  # escnn's fibre group is a C2 acting on space by the mirror
    ft = nn.FieldType(gs, [gs.regular_repr])
    act = FieldTypeAction(ft)
    assert act.group == D(1)
    x = torch.randn(1, 2, 6, 6, dtype=torch.float64)
    for g in act.exact_elements():
        assert (act(g, x) - nn.GeometricTensor(x, ft).transform(act.escnn_element(g)).tensor).abs().max() < 1e-12
    odd = gspaces.flipRot2dOnR2(3, axis=0.3)
    with pytest.raises(InvalidArgument, match="default reflection axis"):
        FieldTypeAction(nn.FieldType(odd, [odd.regular_repr]))
