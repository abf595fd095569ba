"""The records a check leaves: what was measured, what it was judged against, and where it goes.

- :mod:`~eqcheck.results.checks`: :class:`CheckResult`, :class:`ElementError`, :class:`Precision`;
- :mod:`~eqcheck.results.layers`: per-layer and Lie-derivative records (:class:`TraceResult`,
  :class:`LayerError`, :class:`LieResult`, :class:`FieldError`);
- :mod:`~eqcheck.results.tolerance`: the :class:`Tolerance` value (the policy that picks one is
  :mod:`eqcheck.check.tolerance`);
- :mod:`~eqcheck.results.recorder`: ``recording()`` / ``record()``, the collector behind
  ``results.json`` (docs/RESULTS_SCHEMA.md);
- :mod:`~eqcheck.results.jsonnum`: numbers in JSON (NaN and infinities as strings).
"""

from eqcheck.results.checks import STATUSES, CheckResult, ElementError, Precision
from eqcheck.results.layers import FieldError, LayerError, LieResult, TraceResult
from eqcheck.results.recorder import record, recording
from eqcheck.results.tolerance import Tolerance

__all__ = ["STATUSES", "CheckResult", "ElementError", "Precision", "FieldError", "LayerError", "LieResult",
           "TraceResult", "Tolerance", "record", "recording"]
