"""Refinement verdicts: a falling error passes with its slope, a plateau fails with its floor,
one level is the labelled fallback, and bad ladders are refused with the fix."""

from __future__ import annotations

import pytest

from eqcheck.errors import InvalidArgument
import torch

from eqcheck.inputs import BandLimitedField
from eqcheck.inputs.refinement import FALLBACK_BOUND, check_refined, refine, refinement_verdict, single_level_verdict


def test_discretisation_error_passes_with_its_slope():
    v = refinement_verdict([0.05, 0.2, 0.1], [0.0024, 0.04, 0.01])  # any order; slope 2
    assert v.status == "passed" and v.floor is None and not v.fallback
    assert v.slope == pytest.approx(2.0, abs=0.05) and v.levels == [0.2, 0.1, 0.05]
    assert "falls" in v.reason


def test_plateau_fails_with_its_floor():
    v = refinement_verdict([0.2, 0.1, 0.05], [1.41, 1.41, 1.35])
    assert v.status == "failed" and v.floor == pytest.approx(1.35) and abs(v.slope) < 0.1
    # falling at first, then a floor: the finest step decides
    w = refinement_verdict([0.4, 0.2, 0.1, 0.05], [0.4, 0.1, 0.05, 0.049])
    assert w.status == "failed" and w.slope > 0.5 and w.finest_slope < 0.1


def test_single_level_is_a_labelled_fallback():
    v = single_level_verdict(0.3)
    assert v.passed and v.fallback and "FALLBACK" in v.reason and v.slope is None
    assert not single_level_verdict(FALLBACK_BOUND * 1.1).passed
    assert refine(lambda s: 0.3, [0.1]).fallback


def test_refine_measures_each_step():
    seen = []
    v = refine(lambda s: seen.append(s) or s["h"] ** 1.5, [{"h": 0.2}, {"h": 0.1}, {"h": 0.05}], level_of=lambda s: s["h"])
    assert len(seen) == 3 and v.passed and v.slope == pytest.approx(1.5)
    assert v.to_json()["status"] == "passed"


@pytest.mark.parametrize("levels, errors, match", [
    ([0.1], [0.1], "at least two distinct levels"),
    ([0.1, 0.1], [0.1, 0.2], "at least two distinct levels"),
    ([0.1, 0.2], [0.1], "differ in length"),
    ([0.1, -0.2], [0.1, 0.2], "positive"),
])
def test_bad_ladders(levels, errors, match):
    with pytest.raises(InvalidArgument, match=match):
        refinement_verdict(levels, errors)
    with pytest.raises(InvalidArgument, match="empty"):
        refine(lambda s: 0.0, [])


# --- check_refined: the whole check over a ladder -------------------------------------------------

def _moment(x: torch.Tensor, power: int = 1, blur: bool = True) -> torch.Tensor:
    """Image -> one point: the centre of mass of ``I**2`` after a 3x3 binomial blur (a discretised,
    exactly rotating map: the blur is only C4-symmetric on the grid, so at 45 degrees it errs by a
    discretisation error that falls with refinement). ``power=3`` weighs the coordinates by
    ``(x**3, y**3)``: that commutes with the quarter turns and not with 45 degrees (a structural
    error, a floor)."""
    if blur:
        k = torch.tensor([1.0, 2.0, 1.0], dtype=x.dtype)
        k = (k[:, None] * k[None, :] / 16).expand(x.shape[1], 1, 3, 3)
        x = torch.nn.functional.conv2d(x, k, padding=1, groups=x.shape[1])
    S = x.shape[-1]
    t = (torch.arange(S, dtype=x.dtype) - (S - 1) / 2) / (S / 2)
    w = x.square().sum(1)
    px, py = (w * t**power).sum((-2, -1)), (w * (-t[:, None]) ** power).sum((-2, -1))
    return torch.stack([px, py, w.sum((-2, -1))], -1)[:, None] / (S * S)


def test_check_refined_passes_a_discretisation_error_and_fails_c4_only_and_bias():
    from eqcheck import C, PointsRotation

    G = C(8)
    field = BandLimitedField(channels=2, bandwidth=3.0, seed=3)
    ladder = [24, 48, 96]
    ok = check_refined(_moment, field, PointsRotation(G), list(range(8)), ladder, group=G, record=False)
    assert ok.status == "passed", ok.reason
    odd = [e for e in ok.elements if not e.exact]
    assert len(odd) == 4 and all(e.status == "passed" and "falls" in e.reason for e in odd), [e.reason for e in odd]
    assert all(e.rel_norm > 1e-12 for e in odd), "45 degrees is off the grid: something must be measured"
    assert "refinement ladder 24 (0.25), 48 (0.125)" in ok.reason and "slope" in ok.reason

    cubic = check_refined(lambda x: _moment(x, power=3), field, PointsRotation(G), list(range(8)), ladder,
                          group=G, record=False)
    assert cubic.status == "failed", cubic.reason
    assert all(e.status == "passed" for e in cubic.elements if e.exact)  # right on C4 ...
    assert all(e.status == "failed" and "plateaus" in e.reason for e in cubic.elements if not e.exact)  # ... wrong at 45
    floor = min(e.rel_norm for e in cubic.elements if not e.exact)
    assert floor > 10 * max(e.rel_norm for e in odd), (floor, [e.rel_norm for e in odd])

    bias = torch.tensor([0.01, 0.0, 0.0], dtype=torch.float64)
    biased = check_refined(lambda x: _moment(x) + bias, field, PointsRotation(G), [1, 2], ladder, group=G, record=False)
    assert biased.status == "failed" and all(e.status == "failed" for e in biased.elements)


def test_check_refined_judges_an_error_already_at_rounding_as_passed():
    """The total mass of a band-limited field, placed on the rotation axis: in float32 its quadrature
    is exact to rounding at every level (measured in float64: 6e-8 at 64 px, 7e-10 at 128), so the
    ladder is flat at rounding, and that is no breakage. Off the axis the same point does not
    rotate: a structural floor (the negative control)."""
    from eqcheck import C, PointsRotation

    G = C(8)
    field = BandLimitedField(channels=1, bandwidth=2.0, seed=1)

    def on_axis(x):
        mass = _moment(x, blur=False)[..., 2:]
        return torch.cat([torch.zeros_like(mass), torch.zeros_like(mass), mass], -1)

    def scene(size):
        return lambda g: field.render(g, size, dtype=torch.float32)

    s = check_refined(on_axis, scene, PointsRotation(G), [1, 3], [64, 128], level_of=field.cycles_per_pixel,
                      group=G, record=False)
    assert s.status == "passed" and all("at rounding" in e.reason for e in s.elements), [e.reason for e in s.elements]
    off = check_refined(lambda x: on_axis(x) + torch.tensor([1.0, 0.0, 0.0], dtype=x.dtype), scene,
                        PointsRotation(G), [1, 3], [64, 128], level_of=field.cycles_per_pixel, group=G, record=False)
    assert off.status == "failed" and all("plateaus" in e.reason for e in off.elements)


@pytest.mark.parametrize("kwargs, match", [
    (dict(ladder=[32]), "at least two steps"),
    (dict(ladder=[32, 32]), "must differ"),
    (dict(scene=42), "BandLimitedField or a callable"),
])
def test_check_refined_bad_arguments(kwargs, match):
    from eqcheck import C, PointsRotation

    G = C(8)
    args = dict(scene=BandLimitedField(1, 2.0), ladder=[32, 64])
    args.update(kwargs)
    with pytest.raises(InvalidArgument, match=match):
        check_refined(_moment, args["scene"], PointsRotation(G), [1], args["ladder"], group=G, record=False)


def test_check_refined_reports_a_module_that_fails_at_one_level_as_an_error():
    from eqcheck import C, PointsRotation

    G = C(8)

    def fails_when_large(x):
        if x.shape[-1] > 32:
            raise RuntimeError("out of memory at 64 px")
        return _moment(x)

    r = check_refined(fails_when_large, BandLimitedField(1, 2.0), PointsRotation(G), [1, 2], [32, 64], group=G,
                      record=False)
    assert r.status == "error" and all(e.status == "error" and "out of memory" in e.reason for e in r.elements)
