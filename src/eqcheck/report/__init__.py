"""eqcheck.report: the HTML equivariance-error report, rendered from the results JSON.

JSON first (``eqcheck.results/1``, docs/RESULTS_SCHEMA.md, written by the eqcheck pytest plugin),
HTML rendered from it: one self-contained ``index.html`` (figures as PNG ``data:`` URIs, CSS
inline, no script, no network request of any kind), jinja2 with autoescape on.

>>> from eqcheck.report import load_results, render            # doctest: +SKIP
>>> render(load_results("reports/results.json"), "reports/")     # doctest: +SKIP
PosixPath('reports/index.html')

Command line: ``eqcheck report --results reports/results.json --out reports/``.
"""

from eqcheck.report.page import render
from eqcheck.report.schema import (
    SCHEMA_ID,
    ResultsNotFound,
    ResultsSchemaError,
    load_results,
    validate_results,
)

__all__ = [
    "SCHEMA_ID",
    "ResultsNotFound",
    "ResultsSchemaError",
    "load_results",
    "render",
    "validate_results",
]
