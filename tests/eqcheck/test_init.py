"""eqcheck's public API: ``__all__`` lists exactly the public names, and each resolves."""

from __future__ import annotations

import subprocess
import sys
import types

import pytest

import eqcheck

# eqcheck's own unit tests: their deliberately broken functions are no claim about the project.
pytestmark = pytest.mark.eqcheck_no_record


def test_all_lists_exactly_the_public_names():
    for name in eqcheck.__all__:
        assert getattr(eqcheck, name) is not None, name
    public = {
        n for n in dir(eqcheck)
        if not n.startswith("_") and not isinstance(getattr(eqcheck, n), types.ModuleType) and n != "annotations"
    }
    assert public == set(eqcheck.__all__)
    assert len(eqcheck.__all__) == len(set(eqcheck.__all__))


def test_unknown_names_raise_attribute_error():
    try:
        eqcheck.no_such_thing  # noqa: B018
    except AttributeError as e:
        assert "no_such_thing" in str(e)
    else:  # pragma: no cover
        raise AssertionError("expected AttributeError")


def test_import_is_light():
    """The plugin imports eqcheck in every pytest run: no torch, no escnn (jax x64 trap)."""
    code = "import sys, eqcheck, eqcheck.plugin; print('torch' in sys.modules, 'escnn' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
