"""CheckSettings: the options of a check in one frozen, validated object (like hypothesis settings)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from eqcheck import C, ImageRotation, InvalidArgument, check_equivariance
from eqcheck.check import CheckSettings as FromCheck
from eqcheck.check.settings import OPTION_NAMES, CheckSettings

# eqcheck's own unit tests: their deliberately broken functions are no claim about the project.
pytestmark = pytest.mark.eqcheck_no_record

ROT8 = ImageRotation(C(8))


def _img():
    return torch.rand(1, 1, 9, 9, generator=torch.Generator().manual_seed(0))


def test_settings_and_keywords_make_the_same_check():
    torch.manual_seed(0)
    conv = torch.nn.Conv2d(1, 1, 3, padding=1)
    a = check_equivariance(conv, _img(), ROT8, ROT8, rtol=1e-2, approx_rtol=0.9, name="c", record=False)
    s = CheckSettings(rtol=1e-2, approx_rtol=0.9, name="c", record=False)
    b = check_equivariance(conv, _img(), ROT8, ROT8, settings=s)
    assert a.to_json() == b.to_json()
    c = check_equivariance(conv, _img(), ROT8, ROT8, settings=s, rtol=1.0)  # a keyword overrides a field
    assert c.elements[2].tolerance.rtol == 1.0 and s.rtol == 1e-2
    assert FromCheck is CheckSettings


def test_settings_are_frozen_and_validated_at_construction():
    s = CheckSettings(dtype=torch.float64)
    assert s.dtype == "float64"
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.rtol = 1.0  # type: ignore[misc]
    for bad, match in [(dict(mode="training"), "mode must be one of"), (dict(rtol=-1.0), "rtol must be >= 0"),
                       (dict(atol=float("nan")), "atol must be finite"), (dict(n_samples=-1), "n_samples"),
                       (dict(orbit_batch="yes"), "orbit_batch"), (dict(stochastic="random"), "stochastic"),
                       (dict(expected="ok"), "expected"), (dict(dtype="int64"), "floating-point"),
                       (dict(precision=1), "precision must be bool")]:
        with pytest.raises(InvalidArgument, match=match):
            CheckSettings(**bad)


def test_unknown_options_are_refused_with_a_suggestion():
    with pytest.raises(InvalidArgument, match="unknown check option 'rtoll'; did you mean 'rtol'"):
        check_equivariance(lambda x: x, _img(), ROT8, ROT8, rtoll=1e-3)
    with pytest.raises(InvalidArgument, match="settings must be a CheckSettings"):
        check_equivariance(lambda x: x, _img(), ROT8, ROT8, settings={"rtol": 1e-3})
    assert "approx_rtol" in OPTION_NAMES and "record" in OPTION_NAMES
