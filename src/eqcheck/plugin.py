"""The eqcheck pytest plugin (entry point ``pytest11``).

Registers the ``equivariance`` marker and the hypothesis profiles:

* ``EQCHECK_PROFILE=fast`` (default): few examples, for ``make verify``;
* ``EQCHECK_PROFILE=thorough``: many examples, for nightly runs.
"""

from __future__ import annotations

import os

import pytest


def _register_hypothesis_profiles() -> None:
    from hypothesis import HealthCheck, settings

    common = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    settings.register_profile("fast", max_examples=8, derandomize=True, **common)
    settings.register_profile("thorough", max_examples=200, **common)
    name = os.environ.get("EQCHECK_PROFILE", "fast")
    if name not in ("fast", "thorough"):
        raise pytest.UsageError(
            f"EQCHECK_PROFILE must be 'fast' or 'thorough', got {name!r}"
        )
    settings.load_profile(name)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "equivariance: an equivariance property suite (select with `pytest -m equivariance`)",
    )
    _register_hypothesis_profiles()
