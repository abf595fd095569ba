"""Results per layer and of the Lie derivative, as dataclasses with a JSON form
(docs/RESULTS_SCHEMA.md): :class:`LayerRecord` and :class:`TraceResult` (per-layer blame,
:func:`eqcheck.trace_equivariance`), :class:`LieResult` (:func:`eqcheck.lie_derivative`), and
:class:`FieldRecord` (one field of a structured output).

They are records of measurements with a verdict, not exceptions; round two's names
``LayerError`` and ``FieldError`` remain as aliases. ``from_json(obj.to_json()) == obj`` for every class.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from eqcheck.results.jsonnum import num_from_json as _unnum
from eqcheck.results.jsonnum import num_to_json as _num
from eqcheck.results.figures import Figures, verdict
from eqcheck.results.tolerance import Tolerance

__all__ = ["FieldRecord", "LayerRecord", "FieldError", "LayerError", "TraceResult", "LieResult", "fields_to_json",
           "fields_from_json", "fields_from_figures"]


@dataclasses.dataclass
class FieldRecord:
    """The error of one field (one tensor leaf) of a structured output, measured against that
    field's own scale: ``abs_max``, ``rel_max``, ``rel_norm`` and ``ratio`` as in
    :class:`~eqcheck.results.checks.ElementRecord`, ``worst_index`` within the field; ``status``
    ``"passed"``/``"failed"``; ``reason`` e.g. when the field is exactly zero on both sides."""

    abs_max: float | None = None
    rel_max: float | None = None
    rel_norm: float | None = None
    ratio: float | None = None
    status: str = "passed"
    worst_index: list[int] | None = None
    reason: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"abs_max": _num(self.abs_max), "rel_max": _num(self.rel_max), "rel_norm": _num(self.rel_norm),
                "ratio": _num(self.ratio), "status": self.status, "worst_index": self.worst_index,
                "reason": self.reason}

    @classmethod
    def from_figures(cls, f: Figures) -> "FieldRecord":
        """The record of one field's :class:`~eqcheck.results.figures.Figures`, judged by
        :func:`~eqcheck.results.figures.verdict`."""
        return cls(abs_max=f.abs_max, rel_max=f.rel_max, rel_norm=f.rel_norm, ratio=f.ratio,
                   status=verdict(f.ratio), worst_index=f.worst_index, reason=f.note)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "FieldRecord":
        return cls(abs_max=_unnum(d.get("abs_max")), rel_max=_unnum(d.get("rel_max")),
                   rel_norm=_unnum(d.get("rel_norm")), ratio=_unnum(d.get("ratio")),
                   status=d.get("status", "passed"), worst_index=d.get("worst_index"),
                   reason=d.get("reason", ""))


def fields_from_figures(figures: Figures) -> dict[str, FieldRecord] | None:
    """``{field: FieldRecord}`` of a structured output's figures, or None for a single tensor."""
    return None if figures.fields is None else {k: FieldRecord.from_figures(v) for k, v in figures.fields.items()}


def fields_to_json(fields: dict[str, FieldRecord] | None) -> dict[str, Any] | None:
    """``{field: FieldRecord.to_json()}`` or None."""
    return None if fields is None else {k: v.to_json() for k, v in fields.items()}


def fields_from_json(d: dict[str, Any] | None) -> dict[str, FieldRecord] | None:
    """The inverse of :func:`fields_to_json`."""
    return None if d is None else {k: FieldRecord.from_json(v) for k, v in d.items()}


@dataclasses.dataclass
class LayerRecord:
    """The equivariance error at one module's output in a traced run (see :func:`trace_equivariance`).

    ``rel_error`` is the ``rel_max`` of the module's output in the run on ``g.x`` against
    ``g`` applied to its output in the run on ``x`` (the error accumulated up to this module).
    ``local_rel_error`` is the module alone on its own recorded input: ``module(g . in)`` against
    ``g . module(in)`` (None when its input representation is unknown), judged by ``local_status``.
    ``fields``: per-field figures of the accumulated error when the module's output is structured
    (a tuple, dict, named tuple or dataclass), else None.
    """

    module: str
    kind: str
    status: str
    rel_error: float | None = None
    rel_norm: float | None = None
    abs_error: float | None = None
    local_rel_error: float | None = None
    local_status: str | None = None
    exact: bool | None = None
    out_action: str = ""
    tolerance: Tolerance | None = None
    reason: str = ""
    fields: dict[str, FieldRecord] | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "module": self.module,
            "kind": self.kind,
            "status": self.status,
            "rel_error": _num(self.rel_error),
            "rel_norm": _num(self.rel_norm),
            "abs_error": _num(self.abs_error),
            "local_rel_error": _num(self.local_rel_error),
            "local_status": self.local_status,
            "exact": self.exact,
            "out_action": self.out_action,
            "tolerance": None if self.tolerance is None else self.tolerance.to_json(),
            "reason": self.reason,
            "fields": fields_to_json(self.fields),
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "LayerRecord":
        tol = d.get("tolerance")
        return cls(
            module=d["module"],
            kind=d.get("kind", ""),
            status=d["status"],
            rel_error=_unnum(d.get("rel_error")),
            rel_norm=_unnum(d.get("rel_norm")),
            abs_error=_unnum(d.get("abs_error")),
            local_rel_error=_unnum(d.get("local_rel_error")),
            local_status=d.get("local_status"),
            exact=d.get("exact"),
            out_action=d.get("out_action", ""),
            tolerance=None if tol is None else Tolerance.from_json(tol),
            reason=d.get("reason", ""),
            fields=fields_from_json(d.get("fields")),
        )


#: Round two's names (they are records, not exceptions).
FieldError = FieldRecord
LayerError = LayerRecord


@dataclasses.dataclass
class TraceResult:
    """Per-layer blame for one group element: the layers in execution order, the first that breaks.

    ``first_failure`` is the name of the first module (in the order the modules finished) whose
    output error exceeds its tolerance, or whose call raised / returned NaN; None if none did.
    ``skipped`` names the modules whose representation is unknown (not compared).
    ``status``: the first failing layer's status (``"failed"`` or ``"error"``), ``"passed"`` when
    every compared layer passed, ``"untested"`` when no layer could be compared (nothing declared:
    ``reason`` says how to declare).
    """

    name: str
    element: str
    dtype: str
    layers: list[LayerRecord] = dataclasses.field(default_factory=list)
    first_failure: str | None = None
    skipped: list[str] = dataclasses.field(default_factory=list)
    test: str | None = None
    model: str | None = None
    status: str = "passed"
    reason: str = ""

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    def layer(self, module: str) -> LayerRecord:
        """The entry of the module named ``module`` (KeyError listing the traced names otherwise)."""
        for layer in self.layers:
            if layer.module == module:
                return layer
        raise KeyError(f"no traced module named {module!r}; traced: {[l.module for l in self.layers]}")

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "test": self.test,
            "model": self.model,
            "element": self.element,
            "dtype": self.dtype,
            "layers": [l.to_json() for l in self.layers],
            "first_failure": self.first_failure,
            "skipped": list(self.skipped),
            "status": self.status,
            "reason": self.reason,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any] | str) -> "TraceResult":
        if isinstance(d, str):
            d = json.loads(d)
        return cls(
            name=d["name"],
            element=d["element"],
            dtype=d.get("dtype", ""),
            layers=[LayerRecord.from_json(l) for l in d.get("layers", [])],
            first_failure=d.get("first_failure"),
            skipped=list(d.get("skipped", [])),
            test=d.get("test"),
            model=d.get("model"),
            status=d.get("status", _old_status(d)),
            reason=d.get("reason", ""),
        )


def _old_status(d: dict[str, Any]) -> str:
    """The status of a trace recorded before traces had one: its first failure's, else passed."""
    first = d.get("first_failure")
    if first is None:
        return "passed" if d.get("layers") else "untested"
    layer = next((l for l in d.get("layers", []) if l.get("module") == first), {})
    return layer.get("status", "failed")


@dataclasses.dataclass
class LieResult:
    """A Lie derivative figure (see :mod:`eqcheck.diagnose.lie`) for a model or one of its layers.

    ``kind`` names the norm: ``"mean |Lf|"`` (the released code of Gruver et al.) or
    ``"||Lf||^2 / n"`` (the paper's normalised squared norm). ``status`` is ``"measured"`` or
    ``"untested"`` (with ``reason``, e.g. a fibre representation with no continuous-angle action).
    ``region``: ``"disc"`` (image outputs measured on the inscribed disc) or ``"all"``.

    ``value`` is in output units per radian (absolute); ``relative = value / scale`` is unit-free,
    with ``scale`` the same norm of the output ``f(x)`` itself over the same region
    (``mean |f(x)|`` or ``||f(x)||^2 / n``), so models with different output magnitudes compare.
    ``relative`` is None when the output is exactly zero (``scale == 0``: nothing to compare to).
    """

    model: str
    layer: str
    value: float | None
    kind: str
    status: str = "measured"
    reason: str = ""
    step: float | None = None
    region: str = "all"
    test: str | None = None
    relative: float | None = None
    scale: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "layer": self.layer,
            "value": _num(self.value),
            "kind": self.kind,
            "status": self.status,
            "reason": self.reason,
            "step": self.step,
            "region": self.region,
            "test": self.test,
            "relative": _num(self.relative),
            "scale": _num(self.scale),
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "LieResult":
        return cls(
            model=d["model"],
            layer=d["layer"],
            value=_unnum(d.get("value")),
            kind=d["kind"],
            status=d.get("status", "measured"),
            reason=d.get("reason", ""),
            step=d.get("step"),
            region=d.get("region", "all"),
            test=d.get("test"),
            relative=_unnum(d.get("relative")),
            scale=_unnum(d.get("scale")),
        )
