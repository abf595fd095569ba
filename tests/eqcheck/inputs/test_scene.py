"""check_rendered and AngularMoment: rendered inputs, exact outputs or an exact summary, with
positive and negative controls (a steerable layer passes; a wrong fibre permutation fails)."""

from __future__ import annotations

import math

import pytest
import torch

from eqcheck import C, FieldTypeAction, ImageRotation, PointsRotation
from eqcheck.errors import InvalidArgument
from eqcheck.inputs import AngularMoment, BandLimitedField, check_rendered, output_round_trip
from eqcheck.inputs.summaries import angular_moment, expected_moment, moment_weights

G = C(8)


def test_moment_of_a_field_rotated_by_90_is_exact():
    fa = FieldTypeAction(_regular_type(2))
    F = torch.randn(2, 16, 10, 10, dtype=torch.float64)
    for k in (2, 4, 6):
        g = G.element(index=k)
        for m in (0, 1, 2):
            a = angular_moment(fa(g, F), m)
            b = expected_moment(angular_moment(F, m), fa.fibre_matrix(g), g.radians, m)
            torch.testing.assert_close(a, b, atol=1e-12, rtol=1e-12)
    assert moment_weights(4, 0).imag.abs().max() == 0  # exact by construction: z^0 = 1, times a real window


def _regular_type(n):
    from escnn import gspaces, nn as enn

    gs = gspaces.rot2dOnR2(8)
    return enn.FieldType(gs, n * [gs.regular_repr])


def _steerable_conv(seed=0):
    from escnn import gspaces, nn as enn

    gs = gspaces.rot2dOnR2(8)
    torch.manual_seed(seed)
    conv = enn.R2Conv(enn.FieldType(gs, [gs.trivial_repr]), _regular_type(2), 5, padding=2)
    return conv.eval()


def test_rendered_field_through_a_steerable_conv_passes_and_a_wrong_permutation_fails():
    conv = _steerable_conv()
    fa = FieldTypeAction(conv.out_type)
    field = BandLimitedField.at_pixel_bandwidth(0.05, 33, channels=1, seed=0)

    def render(g):
        return field.render(g, 33, dtype=torch.float32)

    def f(x):
        return conv(conv.in_type(x)).tensor

    ok = check_rendered(f, render, fa, [0, 1, 2, 3], group=G, summary=AngularMoment(fa), rtol=0.05, record=False)
    assert ok.status == "passed", ok
    assert ok.elements[2].exact and not ok.elements[1].exact
    swap = torch.tensor([8 * f_ + j for f_ in range(2) for j in (1, 0, 3, 2, 5, 4, 7, 6)])
    bad = check_rendered(lambda x: f(x)[:, swap], render, fa, [1, 2], group=G, summary=AngularMoment(fa),
                         rtol=0.05, record=False)
    assert bad.status == "failed" and bad.elements[0].status == "failed" and bad.elements[1].status == "passed"
    assert bad.elements[0].rel_norm > 10 * ok.elements[1].rel_norm, (bad.elements[0].rel_norm, ok.elements[1].rel_norm)


def test_exact_output_action_needs_no_summary_and_spatial_output_needs_one():
    def spin(x):  # image -> its "centre of mass" point: an exactly rotating output
        S = x.shape[-1]
        t = torch.arange(S, dtype=x.dtype) - (S - 1) / 2
        w = x.sum(1)
        return torch.stack([(w * t).sum((-2, -1)), (w * -t[:, None]).sum((-2, -1)), w.sum((-2, -1))], -1)[:, None]

    field = BandLimitedField(1, 3.0, seed=1)
    r = check_rendered(spin, lambda g: field.render(g, 48), PointsRotation(G), [1, 2, 3], rtol=1e-2, record=False)
    assert r.status == "passed", r
    m = check_rendered(spin, lambda g: field.render(g, 48), PointsRotation(G), [1, 2], rtol="measure", record=False)
    assert m.status == "passed" and m.elements[0].status == "untested" and m.elements[0].rel_norm > 0
    assert m.elements[1].status == "passed" and "measured only" in m.reason
    with pytest.raises(InvalidArgument, match="'measure'"):
        check_rendered(spin, lambda g: field.render(g, 48), PointsRotation(G), [1], rtol="loose")
    with pytest.raises(InvalidArgument, match="pass rtol="):
        check_rendered(spin, lambda g: field.render(g, 48), PointsRotation(G), [1])
    with pytest.raises(InvalidArgument, match="interpolates"):
        check_rendered(lambda x: x, lambda g: field.render(g, 16), ImageRotation(G), [1], rtol=0.1)


def test_output_round_trip_reports_the_harness_share():
    fa = FieldTypeAction(_regular_type(1))
    y = torch.randn(1, 8, 16, 16, dtype=torch.float64)
    assert output_round_trip(fa, G.element(index=2), y) < 1e-12
    assert output_round_trip(fa, G.element(index=1), y) > 0.05  # white noise: interpolation loses much
    assert math.isfinite(output_round_trip(fa, G.element(index=3), y))


def test_a_raising_or_nan_module_is_an_error_with_the_reason_not_a_traceback():
    field = BandLimitedField(1, 2.0, seed=0)

    def boom(x):
        raise RuntimeError("boom")

    def nan(x):
        return torch.full((x.shape[0], 1, 3), float("nan"), dtype=x.dtype)

    r = check_rendered(boom, lambda g: field.render(g, 16), PointsRotation(G), [1, 2], rtol=0.5, record=False)
    assert r.status == "error" and all(e.status == "error" and "RuntimeError: boom" in e.reason for e in r.elements)
    n = check_rendered(nan, lambda g: field.render(g, 16), PointsRotation(G), [1, 2], rtol=0.5, record=False)
    assert n.status == "error" and all("not finite" in e.reason and "3 NaN" in e.reason for e in n.elements)
    # negative control: the same call on a finite, rotating output is judged, not an error
    ok = check_rendered(_centre_of_mass, lambda g: field.render(g, 16), PointsRotation(G), [1, 2], rtol=0.5,
                        record=False)
    assert ok.status == "passed", ok
    # an output that is exactly zero everywhere measured nothing: untested, as in check_equivariance
    zero = check_rendered(lambda x: torch.zeros(x.shape[0], 1, 3, dtype=x.dtype), lambda g: field.render(g, 16),
                          PointsRotation(G), [1, 2], rtol=0.5, record=False)
    assert zero.status == "untested" and "exactly zero" in zero.reason, zero


def _centre_of_mass(x):
    """image -> the point at its centre of mass, (x, y, mass): rotates exactly with the image."""
    S = x.shape[-1]
    t = torch.arange(S, dtype=x.dtype) - (S - 1) / 2
    w = x.sum(1)
    return torch.stack([(w * t).sum((-2, -1)), (w * -t[:, None]).sum((-2, -1)), w.sum((-2, -1))], -1)[:, None]
