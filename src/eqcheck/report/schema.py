"""Reading and validating the results JSON (``eqcheck.results/1``, docs/RESULTS_SCHEMA.md).

The report is rendered from this file only. :func:`validate_results` checks every key the report
reads, with the types the schema gives; keys it does not know are kept and ignored (the schema
says keys may be added). Optional sections (``checks``, ``curves``, ``traces``, ``lie``,
``meshes``, ``training``) may be missing: the page then says what is absent.

An error names the JSON path of the bad value, what was expected and what was found, e.g.::

    results.json: checks[2].status: expected one of 'passed', 'failed', 'untested', 'error',
    found 'ok' (str). Fix the writer of this file (the eqcheck pytest plugin) ...
"""

from __future__ import annotations

import base64
import binascii
import json
import math
import numbers
from pathlib import Path
from typing import Any

from eqcheck.errors import EqcheckError
from eqcheck.util.json_digest import digest_problem

__all__ = [
    "SCHEMA_ID",
    "STATUSES",
    "ResultsSchemaError",
    "ResultsNotFound",
    "load_results",
    "read_json",
    "nesting_depth",
    "MAX_DEPTH",
    "validate_results",
    "is_finite",
    "as_float",
]

SCHEMA_ID = "eqcheck.results/1"
#: Check statuses, from best to worst (the summary colours a cell by its worst status).
STATUSES = ("passed", "untested", "failed", "error")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: Strict JSON cannot hold NaN or infinities: writers spell them as these strings (eqcheck.results.checks).
NONFINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}

_HOW_TO_FIX = (
    "Fix the writer of this file (the eqcheck pytest plugin, or the tool that produced it) so "
    "that it follows docs/RESULTS_SCHEMA.md."
)


class ResultsSchemaError(EqcheckError, ValueError):
    """The results JSON does not follow ``eqcheck.results/1`` (the message gives the JSON path)."""


class ResultsNotFound(EqcheckError, FileNotFoundError):
    """The results file does not exist."""


def _found(value: Any) -> str:
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return f"{text} ({type(value).__name__})"


class _Validator:
    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, expected: str, value: Any, hint: str = "") -> None:
        msg = f"{self.source}: {path}: expected {expected}, found {_found(value)}. "
        msg += hint + " " if hint else ""
        raise ResultsSchemaError(msg + _HOW_TO_FIX)

    def dict(self, value: Any, path: str) -> dict:
        if not isinstance(value, dict):
            self.fail(path, "a JSON object", value)
        return value

    def list(self, value: Any, path: str) -> list:
        if not isinstance(value, list):
            self.fail(path, "a JSON array", value)
        return value

    def str(self, value: Any, path: str, optional: bool = True) -> None:
        if value is None and optional:
            return
        if not isinstance(value, str):
            self.fail(path, "a string" + (" or null" if optional else ""), value)

    def num(self, value: Any, path: str, optional: bool = True) -> None:
        if value is None and optional:
            return
        if isinstance(value, str) and value in NONFINITE:
            return
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            self.fail(path, "a number" + (" or null" if optional else "")
                      + ' (NaN and infinities as "nan", "inf", "-inf")', value)

    def bool(self, value: Any, path: str) -> None:
        if value is not None and not isinstance(value, bool):
            self.fail(path, "true, false or null", value)

    def required(self, obj: dict, key: str, path: str) -> Any:
        if key not in obj:
            self.fail(f"{path}.{key}", f"the key {key!r} (required)", obj,
                      f"Present keys: {sorted(obj)}.")
        return obj[key]

    # -- sections ---------------------------------------------------------------------------

    def tolerance(self, tol: Any, path: str) -> None:
        if tol is None:
            return
        self.dict(tol, path)
        self.num(tol.get("atol"), path + ".atol")
        self.num(tol.get("rtol"), path + ".rtol")
        self.str(tol.get("why"), path + ".why")

    def check(self, check: Any, path: str) -> None:
        self.dict(check, path)
        self.str(self.required(check, "name", path), path + ".name", optional=False)
        status = self.required(check, "status", path)
        if status not in STATUSES:
            self.fail(path + ".status", "one of " + ", ".join(repr(s) for s in STATUSES), status)
        for key in ("test", "model", "stage", "group", "in_action", "out_action", "dtype", "reason"):
            self.str(check.get(key), f"{path}.{key}")
        self.tolerance(check.get("tolerance"), path + ".tolerance")
        for key in ("informative", "degenerate"):
            value = check.get(key)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 0):
                self.fail(f"{path}.{key}", "a count (an integer >= 0) or null", value)
        self.coverage(check.get("coverage"), path + ".coverage")
        elements = check.get("elements")
        if elements is not None:
            for j, el in enumerate(self.list(elements, path + ".elements")):
                self.element(el, f"{path}.elements[{j}]")
        worst = check.get("worst")
        if worst is not None:
            self.dict(worst, path + ".worst")
            self.str(worst.get("label"), path + ".worst.label")
            self.num(worst.get("rel_max"), path + ".worst.rel_max")
        prec = check.get("precision")
        if prec is not None:
            self.dict(prec, path + ".precision")
            for key in ("float32_rel", "float64_rel", "ratio"):
                self.num(prec.get(key), f"{path}.precision.{key}")
            self.str(prec.get("verdict"), path + ".precision.verdict")

    def coverage(self, cov: Any, path: str) -> None:
        if cov is None:
            return
        self.dict(cov, path)
        for key in ("group", "elements"):
            self.str(cov.get(key), f"{path}.{key}")
        for k, gen in enumerate(self.list(cov.get("generators") or [], path + ".generators")):
            self.dict(gen, f"{path}.generators[{k}]")
            self.str(gen.get("label"), f"{path}.generators[{k}].label")
            self.bool(gen.get("covered"), f"{path}.generators[{k}].covered")
        self.num(cov.get("generated"), path + ".generated")
        self.num(cov.get("order"), path + ".order")

    def element(self, el: Any, path: str) -> None:
        self.dict(el, path)
        self.str(self.required(el, "label", path), path + ".label", optional=False)
        for key in ("radians", "abs_max", "abs_mean", "rel_max", "rel_mean", "eps_units", "moved"):
            self.num(el.get(key), f"{path}.{key}")
        self.bool(el.get("exact"), path + ".exact")
        self.bool(el.get("degenerate"), path + ".degenerate")
        self.bool(el.get("passed"), path + ".passed")
        idx = el.get("worst_index")
        if idx is not None:
            for k, i in enumerate(self.list(idx, path + ".worst_index")):
                if isinstance(i, bool) or not isinstance(i, int):
                    self.fail(f"{path}.worst_index[{k}]", "an integer", i)
        self.tolerance(el.get("tolerance"), path + ".tolerance")

    def curve(self, curve: Any, path: str) -> None:
        self.dict(curve, path)
        for key in ("name", "model", "stage", "dtype", "inputs"):
            self.str(curve.get(key), f"{path}.{key}")
        angles = self.list(self.required(curve, "angles_deg", path), path + ".angles_deg")
        errors = self.list(self.required(curve, "rel_error", path), path + ".rel_error")
        for k, a in enumerate(angles):
            self.num(a, f"{path}.angles_deg[{k}]", optional=False)
        for k, e in enumerate(errors):
            self.num(e, f"{path}.rel_error[{k}]")
        if len(angles) != len(errors):
            self.fail(path + ".rel_error", f"{len(angles)} values (one per entry of angles_deg)",
                      errors, f"It has {len(errors)}.")

    def trace(self, trace: Any, path: str) -> None:
        self.dict(trace, path)
        for key in ("name", "element", "first_failure"):
            self.str(trace.get(key), f"{path}.{key}")
        layers = self.list(self.required(trace, "layers", path), path + ".layers")
        for k, layer in enumerate(layers):
            lp = f"{path}.layers[{k}]"
            self.dict(layer, lp)
            self.str(self.required(layer, "module", lp), lp + ".module", optional=False)
            self.num(layer.get("rel_error"), lp + ".rel_error")
            self.str(layer.get("status"), lp + ".status")

    def lie(self, entry: Any, path: str) -> None:
        self.dict(entry, path)
        for key in ("model", "layer", "kind"):
            self.str(entry.get(key), f"{path}.{key}")
        self.num(self.required(entry, "value", path), path + ".value")
        for key in ("relative", "scale"):  # optional: the value over the output's own norm
            self.num(entry.get(key), f"{path}.{key}")

    def mesh(self, entry: Any, path: str) -> None:
        self.dict(entry, path)
        for key in ("model", "caption"):
            self.str(entry.get(key), f"{path}.{key}")
        data = self.required(entry, "png_base64", path)
        self.str(data, path + ".png_base64", optional=False)
        try:
            raw = base64.b64decode(data, validate=True)
        except (binascii.Error, ValueError):
            self.fail(path + ".png_base64", "base64-encoded PNG bytes", data,
                      "It is not valid base64 (use base64.b64encode(png_bytes).decode('ascii')).")
        if not raw.startswith(PNG_MAGIC):
            self.fail(path + ".png_base64", "a PNG image (bytes starting with \\x89PNG)",
                      raw[:8], "Save the picture as PNG before encoding it.")

    def training(self, training: Any, path: str) -> None:
        self.dict(training, path)
        tables = training.get("tables")
        if tables is not None:
            for tname, table in self.dict(tables, path + ".tables").items():
                tp = f"{path}.tables.{tname}"
                for model, row in self.dict(table, tp).items():
                    rp = f"{tp}.{model}"
                    for metric, value in self.dict(row, rp).items():
                        if not isinstance(value, str):
                            self.num(value, f"{rp}.{metric}")
        curves = training.get("curves")
        if curves is not None:
            for model, series in self.dict(curves, path + ".curves").items():
                sp = f"{path}.curves.{model}"
                lengths = set()
                for sname, values in self.dict(series, sp).items():
                    for k, v in enumerate(self.list(values, f"{sp}.{sname}")):
                        self.num(v, f"{sp}.{sname}[{k}]")
                    lengths.add(len(values))
                if len(lengths) > 1:
                    self.fail(sp, "series of equal length (one value per epoch)", series,
                              f"Lengths found: {sorted(lengths)}.")


def validate_results(results: Any, source: str = "results") -> dict:
    """Check ``results`` against ``eqcheck.results/1`` and return it unchanged.

    Raises :class:`ResultsSchemaError` naming the JSON path, the expected and the found value.
    """
    v = _Validator(source)
    v.dict(results, "(top level)")
    schema = results.get("schema")
    if schema != SCHEMA_ID:
        v.fail("schema", repr(SCHEMA_ID), schema,
               "This renderer reads version 1 of the results format; regenerate the file with "
               "this version of eqcheck (`make verify` writes reports/results.json).")
    v.str(results.get("created"), "created")
    if results.get("environment") is not None:
        v.dict(results["environment"], "environment")
    for key, check in (("checks", v.check), ("curves", v.curve), ("traces", v.trace),
                       ("lie", v.lie), ("meshes", v.mesh)):
        section = results.get(key)
        if section is not None:
            for i, entry in enumerate(v.list(section, key)):
                check(entry, f"{key}[{i}]")
    if results.get("training") is not None:
        v.training(results["training"], "training")
    return results


#: The deepest nesting of arrays and objects a results file may hold. The schema's own is 5
#: (``checks[i].elements[j].fields.PATH.worst_index``); 64 leaves room for keys that writers add,
#: and keeps every later walk (validation, the template, ``json.dumps``) far from Python's
#: recursion limit.
MAX_DEPTH = 64


def nesting_depth(value: Any, limit: int = MAX_DEPTH) -> int:
    """How deeply ``value`` nests lists and dicts (a scalar: 0, ``[]``: 1), counted without
    recursion; stops counting past ``limit`` (returns ``limit + 1``)."""
    deepest, todo = 0, [(value, 0)]
    while todo:
        v, d = todo.pop()
        if isinstance(v, (list, dict)):
            d += 1
            if d > limit:
                return limit + 1
            deepest = max(deepest, d)
            todo.extend((x, d) for x in (v.values() if isinstance(v, dict) else v))
    return deepest


def read_json(path: str | Path, what: str, fix: str) -> Any:
    """The JSON value in the file ``path``, or :class:`ResultsSchemaError` in one line saying why
    it cannot be read (not UTF-8, not JSON, nested deeper than :data:`MAX_DEPTH`, unreadable);
    ``what`` names the file's kind, ``fix`` how to get a good one."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ResultsSchemaError(f"{path} is not {what} (not UTF-8 text); {fix}") from None
    except OSError as exc:
        raise ResultsSchemaError(f"cannot read {path}: {exc.strerror or type(exc).__name__}; {fix}") from None
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultsSchemaError(
            f"{path}: not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}. "
            "The file may be truncated (written while a run was interrupted); rerun to "
            "regenerate it."
        ) from None
    except RecursionError:  # json's decoder gives up near Python's recursion limit (~1000 levels)
        value = None
        depth = f"more than {MAX_DEPTH}"
    else:
        d = nesting_depth(value)
        depth = None if d <= MAX_DEPTH else f"more than {MAX_DEPTH}"
    if depth is not None:
        raise ResultsSchemaError(f"{path}: arrays and objects nested {depth} levels deep; {what} nests at "
                                 f"most a few levels (docs/RESULTS_SCHEMA.md); {fix}")
    return value


def load_results(path: str | Path) -> dict:
    """Read and validate a results JSON file; return the parsed dict.

    Raises :class:`ResultsNotFound` when the file is missing and :class:`ResultsSchemaError` when
    it cannot be read, is not valid JSON, nests deeper than :data:`MAX_DEPTH` or does not follow
    the schema.
    """
    path = Path(path)
    if not path.is_file():
        found = "a folder" if path.is_dir() else "nothing"
        raise ResultsNotFound(
            f"results file {str(path)!r} not found (expected the JSON written by the eqcheck "
            f"pytest plugin, found {found}). Run `make verify` to produce reports/results.json, or pass the "
            "right file with --results."
        )
    results = read_json(path, "a results JSON", "pass the file the eqcheck pytest plugin wrote "
                        "(`make verify` writes reports/results.json)")
    damaged = digest_problem(results)
    if damaged:
        raise ResultsSchemaError(f"{path}: {damaged}; rerun the tests (`make verify`) to regenerate it")
    return validate_results(results, source=str(path))


def is_finite(x: Any) -> bool:
    """True for a real, finite number (not None, not NaN, not infinite, not "nan" / "inf")."""
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)


def as_float(x: Any) -> float | None:
    """A schema number as a float: "nan" / "inf" / "-inf" decoded, None kept."""
    if isinstance(x, str):
        return NONFINITE.get(x)
    return None if x is None else float(x)
