"""eqcheck.strategies: what each strategy draws; no degenerate element and no symmetric input unless asked."""

import doctest
import math

import pytest
import torch
from hypothesis import find, given, settings
from hypothesis import strategies as st

import eqcheck.strategies as S
from eqcheck.strategies.element import _generic
from eqcheck.actions import ImageRotation, PointsRotation, RepAction
from eqcheck.errors import InvalidArgument
from eqcheck.groups import SO2, SO3, C
from eqcheck.representations import vector

FIND = settings(max_examples=400, database=None)


def test_doctest():
    import eqcheck.strategies.element
    import eqcheck.strategies.groups

    for module in (S, eqcheck.strategies.element, eqcheck.strategies.groups):
        assert doctest.testmod(module).failed == 0, module.__name__


@pytest.mark.parametrize("G", [C(8), SO2(), SO3()], ids=lambda G: G.name)
def test_elements_shrink_to_the_identity_only_when_asked(G):
    assert find(S.elements(G, identity=True), lambda g: True, settings=FIND).is_identity
    first = find(S.elements(G), lambda g: True, settings=FIND)
    assert not first.is_identity and not S.is_degenerate_element(first)


@pytest.mark.parametrize("G", [C(8), SO2(), SO3()], ids=lambda G: G.name)
def test_no_degenerate_element_even_derandomised(G):
    """The fast profile (8 derandomised examples) and a long random run: never the identity, never
    a rotation below MIN_ANGLE; the near-identity branch still reaches MIN_ANGLE."""
    from eqcheck.strategies.element import MIN_ANGLE, _angle

    seen = []
    for profile in (dict(max_examples=8, derandomize=True), dict(max_examples=60)):
        @settings(database=None, deadline=None, **profile)
        @given(S.elements(G))
        def draw(g):
            seen.append(g)
            assert not S.is_degenerate_element(g), g

        draw()
    assert len(seen) >= 8
    if G.name != "C8":
        near = find(S.elements(G), lambda g: _angle(g) < 2 * MIN_ANGLE, settings=FIND)
        assert MIN_ANGLE <= _angle(near) < 2 * MIN_ANGLE


def test_cyclic_shrinks_to_the_smallest_counterexample():
    assert find(S.elements(C(8)), lambda g: True, settings=FIND).index == 1
    assert find(S.elements(C(8)), lambda g: g.index % 2 == 1 and g.index > 3, settings=FIND).index == 5


def test_so2_special_cases_are_drawn():
    quarter = find(S.elements(SO2()), lambda g: abs(g.radians - math.pi / 2) < 1e-15, settings=FIND)
    assert quarter.degrees == 90
    near = find(S.elements(SO2()), lambda g: min(g.radians % (2 * math.pi), -g.radians % (2 * math.pi)) < 1e-3,
                settings=FIND)
    assert not near.is_identity
    generic = find(S.elements(SO2()), lambda g: 0.1 < g.radians % (math.pi / 2) < 1.4, settings=FIND)
    assert generic in SO2()


def test_so3_special_cases_are_drawn():
    def angle(g):
        return 2 * math.acos(min(1.0, g.quaternion[0]))

    ax = find(S.elements(SO3()), lambda g: abs(angle(g) - math.pi / 2) < 1e-12 and g.radians is None, settings=FIND)
    assert ax.label in ("SO(3) (90° about x)", "SO(3) (90° about y)")
    assert find(S.elements(SO3()), lambda g: 0 < angle(g) < 1e-3, settings=FIND) in SO3()
    generic = find(S.elements(SO3()), lambda g: angle(g) > 0.5 and all(abs(c) > 0.1 for c in g.quaternion), settings=FIND)
    assert generic.radians is None


def test_exact_elements():
    @settings(max_examples=20)
    @given(S.exact_elements(ImageRotation(C(8))), S.exact_elements(ImageRotation(SO2())))
    def check(a, b):
        assert a.index % 2 == 0 and b.degrees in (0, 90, 180, 270)

    check()
    assert find(S.exact_elements(ImageRotation(C(8))), lambda g: True, settings=FIND).index == 2  # the quarter turn
    assert find(S.exact_elements(ImageRotation(C(8)), identity=True), lambda g: True, settings=FIND).is_identity
    # every element of SO(3) acts exactly on points: the whole group is drawn
    g = find(S.exact_elements(PointsRotation(SO3())), lambda g: g.radians is None, settings=FIND)
    assert g in SO3()
    assert find(S.exact_elements(RepAction(vector(SO2()))), lambda g: 0 < g.radians < 1e-3, settings=FIND) in SO2()


@settings(max_examples=20)
@given(S.images(channels=[1, 3], batch_size=[1, 2]))
def test_images(x):
    assert x.dim() == 4 and x.shape[-1] == x.shape[-2] and x.shape[-1] in S.DEFAULT_SIZES
    assert x.shape[1] in (1, 3) and x.dtype == torch.float32 and 0 <= x.min() and x.max() <= 1


def test_images_cover_odd_and_even_sizes_and_shrink():
    assert find(S.images(), lambda x: x.shape[-1] % 2 == 0, settings=FIND).shape == (1, 3, 8, 8)
    assert find(S.images(), lambda x: True, settings=FIND).shape == (1, 3, 5, 5)
    smooth = find(S.images(sizes=33, smooth=True, dtype=torch.float64), lambda x: True, settings=FIND)
    noise = find(S.images(sizes=33, dtype=torch.float64), lambda x: True, settings=FIND)
    roughness = lambda x: (x[..., 1:] - x[..., :-1]).abs().mean() / x.std()  # noqa: E731
    assert roughness(smooth) < 0.2 < roughness(noise)


@settings(max_examples=20)
@given(S.point_clouds(n=[3, 954], batch_size=[None, 2], scale=50.0))
def test_point_clouds(x):
    assert x.shape[-1] == 3 and x.shape[-2] in (3, 954) and x.dim() in (2, 3) and x.dtype == torch.float32


def test_field_tensors():
    escnn = pytest.importorskip("escnn")
    from escnn import gspaces, nn

    gs = gspaces.rot2dOnR2(8)
    ft = nn.FieldType(gs, 2 * [gs.regular_repr])

    @settings(max_examples=10)
    @given(S.field_tensors(ft, size=[7, 8], batch_size=2), S.field_tensors(ft, size=None), S.field_tensors(ft, size=5, geometric=True))
    def check(x, flat, gt):
        assert x.shape[:2] == (2, 16) and x.shape[-1] in (7, 8) and flat.shape == (1, 16)
        assert isinstance(gt, nn.GeometricTensor) and gt.tensor.shape == (1, 16, 5, 5) and gt.type == ft

    check()
    assert escnn is not None
    with pytest.raises(InvalidArgument, match="needs spatial axes"):
        S.field_tensors(ft, size=None, geometric=True)


def test_invalid_arguments():
    with pytest.raises(InvalidArgument, match="sizes must be an integer >= 1, got sizes=0"):
        S.images(sizes=[0, 5])
    with pytest.raises(InvalidArgument, match="channels must be an int, a non-empty sequence"):
        S.images(channels="rgb")
    with pytest.raises(InvalidArgument, match="field_tensors expects an escnn FieldType"):
        S.field_tensors(vector(SO2()))
    with pytest.raises(InvalidArgument, match="action must be Action"):
        S.exact_elements(C(8))
    assert isinstance(S.images(sizes=st.integers(3, 4)), st.SearchStrategy)


@pytest.mark.parametrize("G", [SO2(), SO3()], ids=lambda G: G.name)
def test_generic_elements_are_generic_in_every_example_even_derandomised(G):
    """8 derandomised examples (the fast profile) all draw generic elements; the special ones go
    in @example (special_examples)."""
    from hypothesis import given, settings

    seen = []

    @settings(max_examples=8, derandomize=True, database=None)
    @given(S.generic_elements(G))
    def draw(g):
        seen.append(g)

    draw()
    assert len(seen) == 8 and all(_generic(G, g) for g in seen)
    assert not any(_generic(G, g) for g in S.special_examples(G))
    assert not any(g.is_identity for g in S.special_examples(G))  # the identity is degenerate: no evidence
    assert S.special_examples(G, identity=True)[0].is_identity
    with pytest.raises(Exception, match="finite group"):
        S.generic_elements(C(8))


def test_with_special_examples_runs_every_special_element_then_the_drawn_ones():
    from hypothesis import given, settings

    from eqcheck.groups import SO3
    import eqcheck.strategies as S

    G = SO3()
    seen = []

    @settings(max_examples=5, database=None)
    @S.with_special_examples(G, seed=7)
    @given(g=S.generic_elements(G), seed=st.integers(0, 3))
    def probe(g, seed):
        seen.append((g, seed))

    probe()
    specials = S.special_examples(G)
    assert sorted(g.label for g, _ in seen[:len(specials)]) == sorted(g.label for g in specials)  # explicit examples first
    assert all(s == 7 for _, s in seen[:len(specials)])
    assert len(seen) > len(specials) and all(_generic(G, g) for g, _ in seen[len(specials):])


@settings(max_examples=25, deadline=None)
@given(S.images(channels=[1, 3], sizes=[2, 3, 5, 8], batch_size=[1, 3]), S.images(sizes=9, smooth=True, dtype=torch.float64))
def test_images_are_generic(noise, smooth):
    """Every drawn image is at least GENERIC_MIN away from its image under each quarter turn and flip."""
    from eqcheck.strategies.tensors import GENERIC_MIN, image_asymmetry

    assert (image_asymmetry(noise.double()) > GENERIC_MIN).all() and (image_asymmetry(smooth) > GENERIC_MIN).all()


def test_asymmetry_measure_and_the_mixed_plane():
    from eqcheck.strategies.tensors import ASYMMETRIC_SHARE, _plane, image_asymmetry

    x = torch.rand(1, 2, 7, 7, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    sym = x + torch.rot90(x, 1, (-2, -1)) + torch.rot90(x, 2, (-2, -1)) + torch.rot90(x, 3, (-2, -1))  # C4-invariant
    mirror = x + torch.flip(x, (-1,))  # invariant under one flip only
    assert float(image_asymmetry(torch.ones(1, 3, 5, 5))) == 0.0  # exact: every symmetry permutes equal pixels
    assert float(image_asymmetry(sym)) < 1e-15 and float(image_asymmetry(mirror)) < 1e-15
    assert float(image_asymmetry(x)) > 0.1
    for n in range(2, 18):  # the plane has no grid symmetry at any size, so a symmetric fill is repaired
        assert float(image_asymmetry(_plane(n, torch.float64)[None, None])) > 0.05, n
        mixed = (1 - ASYMMETRIC_SHARE) * torch.ones(1, 1, n, n) + ASYMMETRIC_SHARE * _plane(n, torch.float32)
        assert float(image_asymmetry(mixed.double())) > 1e-3, n


@settings(max_examples=25, deadline=None)
@given(S.point_clouds(n=[3, 5, 200], batch_size=[None, 2], dtype=torch.float64), S.point_clouds(n=2))
def test_point_clouds_are_generic(x, pair):
    from eqcheck.strategies.tensors import GENERIC_MIN, cloud_degeneracy

    assert (cloud_degeneracy(x) > GENERIC_MIN).all() and (cloud_degeneracy(pair) > GENERIC_MIN).all()


def test_cloud_degeneracy_sees_coincident_and_axial_points():
    from eqcheck.strategies.tensors import cloud_degeneracy

    p = torch.randn(6, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    assert float(cloud_degeneracy(p)) > 1e-2
    equal = p.clone()
    equal[3] = equal[1]  # a transposition of nodes 1 and 3 leaves it unchanged
    axial = torch.outer(torch.arange(1.0, 7.0, dtype=torch.float64), torch.tensor([0.0, 0.0, 1.0]))  # on the z axis
    planar = p.clone()
    planar[:, 2] = 0  # the reflection z -> -z fixes every point
    assert float(cloud_degeneracy(equal)) < 1e-12
    assert float(cloud_degeneracy(axial)) < 1e-12 and float(cloud_degeneracy(planar)) < 1e-12
    assert float(cloud_degeneracy(torch.zeros(4, 3, dtype=torch.float64))) < 1e-12


def test_degenerate_inputs_are_refused_with_the_reason():
    with pytest.raises(InvalidArgument, match="low < high .* constant image"):
        S.images(low=0.5, high=0.5)
    with pytest.raises(InvalidArgument, match="scale > 0"):
        S.point_clouds(scale=0.0)
    with pytest.raises(InvalidArgument, match="at least 2 pixels"):
        find(S.images(sizes=1), lambda x: True, settings=FIND)
