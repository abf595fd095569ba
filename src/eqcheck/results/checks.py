"""The results of checks, as dataclasses with a JSON form (docs/RESULTS_SCHEMA.md).

* :class:`ElementRecord`: the errors of ``f(rho_in(g) x)`` against ``rho_out(g) f(x)`` at one group
  element ``g``, and the verdict.
* :class:`CheckResult`: one check over many elements (exact and approximate ones kept apart).
* :class:`Precision`: the float32-vs-float64 verdict (rounding or structural).
* :class:`FieldRecord`: one field of a structured output (dict, named tuple, dataclass, tuple).
* :class:`LayerRecord` / :class:`TraceResult`: per-layer blame of one element, and
  :class:`LieResult`: Lie derivative values (defined in :mod:`eqcheck.results.layers`, re-exported).

The records hold measurements and their verdict; they are not exceptions. Round two's names
``ElementError``, ``FieldError`` and ``LayerError`` remain as aliases of the ``*Record`` classes.

Every class has ``to_json() -> dict`` (plain JSON types, ready for ``json.dumps``) and
``from_json(dict)``; ``from_json(obj.to_json()) == obj``.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from eqcheck.results.jsonnum import num_from_json as _unnum
from eqcheck.results.jsonnum import num_to_json as _num
from eqcheck.results.figures import Figures
from eqcheck.results.layers import (
    FieldError,
    FieldRecord,
    LayerError,
    LayerRecord,
    LieResult,
    TraceResult,
    fields_from_figures,
    fields_from_json,
    fields_to_json,
)
from eqcheck.results.tolerance import Tolerance

__all__ = [
    "STATUSES",
    "ElementRecord",
    "FieldRecord",
    "LayerRecord",
    "ElementError",
    "FieldError",
    "Precision",
    "CheckResult",
    "LayerError",
    "TraceResult",
    "LieResult",
]

#: The statuses of a check: every element within tolerance / some element beyond / the check
#: could not be made (with a reason; never a silent pass) / the module raised, returned NaN or Inf,
#: or changed shape.
STATUSES = ("passed", "failed", "untested", "error")


@dataclasses.dataclass
class ElementRecord:
    """The equivariance error at one group element ``g``.

    With ``a = f(rho_in(g) x)`` (the output on the transformed input) and ``b = rho_out(g) f(x)``
    (the transformed reference output), over all output entries ``i``:

    - ``abs_max = max_i |a_i - b_i|``, ``abs_mean = mean_i |a_i - b_i|``;
    - ``rel_max = max_i |a_i - b_i| / max_i |b_i|`` (the worst entry against the output's scale;
      dividing entry by entry would blow up on entries near zero);
    - ``rel_mean = mean_i |a_i - b_i| / mean_i |b_i|``;
    - ``rel_norm = ||a - b||_2 / ||b||_2`` (the norm-relative error: the headline figure);
    - ``eps_units = rel_max / eps(dtype)``: the error in units of the dtype's machine epsilon;
    - ``ratio``: the judged error over the largest error the tolerance allows (> 1 fails);
    - ``worst_index``: the index of the worst entry in the output (prefixed with the part number
      when the output is a tuple);
    - ``moved = ||rho_in(g) x - x|| / ||x||`` (the largest over the input's tensors, in the check's
      dtype): how far ``g`` moves the input; ``degenerate``: ``moved`` is at rounding level
      (:func:`eqcheck.check.tolerance.degenerate_bound`: the identity, a repeated identity, any
      element on an input it leaves invariant). A degenerate element can confirm only that ``f(x)``
      is a fixed point, not equivariance: when it passes it is no evidence, and does not count
      toward ``passed``; when it fails, the check fails.

    When the output is a tuple, dict, named tuple or dataclass (e.g. an image and a mesh; positions,
    energy and forces), each figure is the maximum of the figures of its fields, each field
    measured against its own scale; ``fields`` then holds each field's figures
    (:class:`FieldRecord`, keyed by the field's path: ``"0"``, ``"energy"``, ``"0.forces"``) and
    ``worst_field`` names the field of ``worst_index``. Both are None for a single tensor.
    """

    label: str
    radians: float | None
    exact: bool
    status: str
    abs_max: float | None = None
    abs_mean: float | None = None
    rel_max: float | None = None
    rel_mean: float | None = None
    rel_norm: float | None = None
    eps_units: float | None = None
    ratio: float | None = None
    worst_index: list[int] | None = None
    tolerance: Tolerance | None = None
    reason: str = ""
    fields: dict[str, FieldRecord] | None = None
    worst_field: str | None = None
    moved: float | None = None
    degenerate: bool = False

    @classmethod
    def measured(cls, label: str, radians: float | None, exact: bool, figures: Figures, status: str,
                 tolerance: Tolerance | None) -> "ElementRecord":
        """The record of an element from its :class:`~eqcheck.results.figures.Figures` and the
        verdict on them (``status``), judged against ``tolerance``."""
        return cls(label=label, radians=radians, exact=exact, status=status, tolerance=tolerance,
                   fields=fields_from_figures(figures), **figures.summary())

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    @property
    def informative(self) -> bool:
        """Measured, judged and not degenerate: evidence either way."""
        return self.status in ("passed", "failed") and not self.degenerate

    @property
    def measure(self) -> float | None:
        """The figure the tolerance judged: ``rel_max`` (metric max) or ``rel_norm`` (norm)."""
        if self.tolerance is not None and self.tolerance.metric == "norm":
            return self.rel_norm
        return self.rel_max

    def to_json(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "radians": _num(self.radians),
            "exact": self.exact,
            "status": self.status,
            "passed": self.passed,
            "abs_max": _num(self.abs_max),
            "abs_mean": _num(self.abs_mean),
            "rel_max": _num(self.rel_max),
            "rel_mean": _num(self.rel_mean),
            "rel_norm": _num(self.rel_norm),
            "eps_units": _num(self.eps_units),
            "ratio": _num(self.ratio),
            "worst_index": self.worst_index,
            "tolerance": None if self.tolerance is None else self.tolerance.to_json(),
            "reason": self.reason,
            "fields": fields_to_json(self.fields),
            "worst_field": self.worst_field,
            "moved": _num(self.moved),
            "degenerate": self.degenerate,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "ElementRecord":
        tol = d.get("tolerance")
        return cls(
            label=d["label"],
            radians=_unnum(d.get("radians")),
            exact=bool(d["exact"]),
            status=d.get("status", "passed" if d.get("passed") else "failed"),
            abs_max=_unnum(d.get("abs_max")),
            abs_mean=_unnum(d.get("abs_mean")),
            rel_max=_unnum(d.get("rel_max")),
            rel_mean=_unnum(d.get("rel_mean")),
            rel_norm=_unnum(d.get("rel_norm")),
            eps_units=_unnum(d.get("eps_units")),
            ratio=_unnum(d.get("ratio")),
            worst_index=d.get("worst_index"),
            tolerance=None if tol is None else Tolerance.from_json(tol),
            reason=d.get("reason", ""),
            fields=fields_from_json(d.get("fields")),
            worst_field=d.get("worst_field"),
            moved=_unnum(d.get("moved")),
            degenerate=bool(d.get("degenerate", False)),
        )


#: Round two's name (it is a record, not an exception).
ElementError = ElementRecord


@dataclasses.dataclass
class Precision:
    """The same check in float32 and float64: rounding or structural?

    ``float32_rel`` / ``float64_rel`` are the worst ``rel_max`` of the compared elements,
    ``ratio = float32_rel / float64_rel``. ``verdict``: ``"rounding"`` (the error shrinks by orders
    of magnitude in float64, or is at float64 rounding level: the network is equivariant, the error
    is arithmetic), ``"structural"`` (it does not shrink: something breaks equivariance, or for an
    approximate element, the interpolation of the action itself), ``"inconclusive"`` (in between),
    ``"unavailable"`` (one of the runs could not be made; ``reason`` says why).
    ``basis`` says which elements were compared.
    """

    float32_rel: float | None
    float64_rel: float | None
    ratio: float | None
    verdict: str
    basis: str = ""
    reason: str = ""

    def to_json(self) -> dict[str, Any]:
        return {
            "float32_rel": _num(self.float32_rel),
            "float64_rel": _num(self.float64_rel),
            "ratio": _num(self.ratio),
            "verdict": self.verdict,
            "basis": self.basis,
            "reason": self.reason,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "Precision":
        return cls(
            float32_rel=_unnum(d.get("float32_rel")),
            float64_rel=_unnum(d.get("float64_rel")),
            ratio=_unnum(d.get("ratio")),
            verdict=d["verdict"],
            basis=d.get("basis", ""),
            reason=d.get("reason", ""),
        )


@dataclasses.dataclass
class CheckResult:
    """The result of :func:`eqcheck.check_equivariance`: one check over many group elements.

    ``status``: ``"passed"`` (every element within its tolerance), ``"failed"`` (some element
    beyond), ``"untested"`` (the check could not be made; ``reason`` says why), ``"error"`` (the
    module raised, returned NaN/Inf or changed shape; ``reason`` says which). Exact and approximate
    elements are in :attr:`exact_elements` and :attr:`approximate_elements`, with separate
    summaries in the JSON form. ``expected``: the status the caller expects, when it says (e.g.
    ``"failed"`` for a negative control), so a report can tell an intended failure from a bug.

    ``informative``: how many elements were evidence (judged and not degenerate; a check with none
    is never ``passed``). ``coverage``: what the check covered of its group (None when not
    recorded, e.g. read from an older file): ``{"group"`` (the group actually checked), ``"order"``
    (its order, None for a continuous group),
    ``"elements"`` (which elements, in words, with their count), ``"generators"`` (a list of
    ``{"label", "covered"}``: a finite group's generators, covered when the informative elements
    generate them; a continuous group's kinds of element, e.g. O(3)'s improper coset),
    ``"generated"`` (the order of the subgroup the informative elements generate, finite groups;
    else None)``}``.
    """

    name: str
    group: str
    in_action: str
    out_action: str
    dtype: str
    status: str
    reason: str = ""
    elements: list[ElementRecord] = dataclasses.field(default_factory=list)
    precision: Precision | None = None
    test: str | None = None
    model: str | None = None
    stage: str | None = None
    mode: str = "eval"
    seed: int | None = None
    expected: str | None = None
    coverage: dict[str, Any] | None = None
    #: Whether :func:`eqcheck.trace_equivariance` can blame a layer of the model checked:
    #: ``"ready"`` (some submodule declares its actions), ``"undeclared"`` (submodules, none
    #: declared), ``"leaf"`` (no submodules, or not a module), None (not asked: a pass).
    blame: str | None = None
    #: The group elements checked, in the order of ``elements`` (not part of the JSON form).
    group_elements: list[Any] = dataclasses.field(default_factory=list, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    @property
    def informative(self) -> int:
        """How many elements were evidence (judged and not degenerate)."""
        return sum(1 for e in self.elements if e.informative)

    @property
    def exact_elements(self) -> list[ElementRecord]:
        return [e for e in self.elements if e.exact]

    @property
    def approximate_elements(self) -> list[ElementRecord]:
        return [e for e in self.elements if not e.exact]

    @staticmethod
    def _worst_of(elements: list[ElementRecord]) -> ElementRecord | None:
        """The element with the largest error relative to its own bound (errors count as worst)."""
        worst, worst_key = None, None
        for e in elements:
            if e.status == "error":
                key = float("inf")
            elif e.ratio is None:
                continue
            else:
                key = e.ratio
            if worst_key is None or key > worst_key:
                worst, worst_key = e, key
        return worst

    @property
    def worst(self) -> ElementRecord | None:
        """The element furthest beyond (or closest to) its tolerance."""
        return self._worst_of(self.elements)

    def summary(self, exact: bool) -> dict[str, Any] | None:
        """Max figures over the exact (or approximate) elements, never mixed; None if there are none."""
        els = [e for e in self.elements if e.exact == exact and e.status != "error"]
        if not els and not [e for e in self.elements if e.exact == exact]:
            return None

        def mx(attr: str) -> float | None:
            vals = [getattr(e, attr) for e in els if getattr(e, attr) is not None]
            return max(vals) if vals else None

        w = self._worst_of([e for e in self.elements if e.exact == exact])
        return {
            "count": sum(1 for e in self.elements if e.exact == exact),
            "informative": sum(1 for e in self.elements if e.exact == exact and e.informative),
            "failed": sum(1 for e in self.elements if e.exact == exact and e.status != "passed"),
            "rel_max": _num(mx("rel_max")),
            "rel_norm": _num(mx("rel_norm")),
            "abs_max": _num(mx("abs_max")),
            "eps_units": _num(mx("eps_units")),
            "worst": None if w is None else w.label,
        }

    def field_summary(self) -> dict[str, dict[str, Any]] | None:
        """Per field of a structured output, over the measured elements: ``count`` (elements
        measuring it), ``failed``, the largest ``rel_max``, ``rel_norm``, ``abs_max``, ``ratio``
        and the ``worst`` element's label; None when the output is a single tensor."""
        out: dict[str, dict[str, Any]] = {}
        for e in self.elements:
            for name, f in (e.fields or {}).items():
                s = out.setdefault(name, {"count": 0, "failed": 0, "rel_max": None, "rel_norm": None,
                                          "abs_max": None, "ratio": None, "worst": None})
                s["count"] += 1
                s["failed"] += f.status != "passed"
                for k in ("rel_max", "rel_norm", "abs_max"):
                    v = getattr(f, k)
                    if v is not None and (s[k] is None or v > s[k]):
                        s[k] = v
                if f.ratio is not None and (s["ratio"] is None or f.ratio > s["ratio"]):
                    s["ratio"], s["worst"] = f.ratio, e.label
        return out or None

    def to_json(self) -> dict[str, Any]:
        w = self.worst
        fs = self.field_summary()
        return {
            "name": self.name,
            "test": self.test,
            "model": self.model,
            "stage": self.stage,
            "group": self.group,
            "in_action": self.in_action,
            "out_action": self.out_action,
            "dtype": self.dtype,
            "mode": self.mode,
            "seed": self.seed,
            "expected": self.expected,
            "blame": self.blame,
            "status": self.status,
            "reason": self.reason,
            "informative": self.informative,
            "degenerate": sum(1 for e in self.elements if e.degenerate),
            "coverage": self.coverage,
            "tolerance": None if w is None or w.tolerance is None else w.tolerance.to_json(),
            "elements": [e.to_json() for e in self.elements],
            "worst": None
            if w is None
            else {
                "label": w.label,
                "exact": w.exact,
                "rel_max": _num(w.rel_max),
                "rel_norm": _num(w.rel_norm),
                "worst_index": w.worst_index,
                "field": w.worst_field,
                "status": w.status,
            },
            "exact": self.summary(True),
            "approximate": self.summary(False),
            "fields": None if fs is None else {k: {kk: _num(vv) if isinstance(vv, float) else vv
                                                  for kk, vv in v.items()} for k, v in fs.items()},
            "precision": None if self.precision is None else self.precision.to_json(),
        }

    def to_json_string(self, **kwargs: Any) -> str:
        """``json.dumps(self.to_json())``; keyword arguments go to :func:`json.dumps`."""
        return json.dumps(self.to_json(), **kwargs)

    @classmethod
    def from_json(cls, d: dict[str, Any] | str) -> "CheckResult":
        if isinstance(d, str):
            d = json.loads(d)
        prec = d.get("precision")
        return cls(
            name=d["name"],
            group=d["group"],
            in_action=d["in_action"],
            out_action=d["out_action"],
            dtype=d["dtype"],
            status=d["status"],
            reason=d.get("reason", ""),
            elements=[ElementRecord.from_json(e) for e in d.get("elements", [])],
            precision=None if prec is None else Precision.from_json(prec),
            test=d.get("test"),
            model=d.get("model"),
            stage=d.get("stage"),
            mode=d.get("mode", "eval"),
            seed=d.get("seed"),
            expected=d.get("expected"),
            coverage=d.get("coverage"),
            blame=d.get("blame"),
        )
