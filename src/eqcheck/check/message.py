"""Formatting a check for people: :func:`format_result` and :func:`hint`.

The message says which identity was checked, the worst element, its output index (and field,
for structured outputs), its error against the tolerance and the reason for that tolerance, exact
and approximate elements separately, each field of a structured output, the float64 verdict when
computed, and a hint on what to do next. The hint sends the reader to
:func:`eqcheck.trace_equivariance` only where a trace can blame a layer (``result.blame ==
"ready"``: some submodule declares its actions); where none does, it says how to declare them.
:func:`format_result` also formats a :class:`~eqcheck.results.layers.TraceResult`: the layers in
the order they ran, the first that breaks.
"""

from __future__ import annotations

import math

from typing import Any

from eqcheck.results.checks import CheckResult, ElementRecord
from eqcheck.results.layers import LayerRecord, TraceResult

__all__ = ["format_result", "format_trace", "hint"]


def _fmt(v: float | None) -> str:
    if v is None:
        return "n/a"
    if v == 0:
        return "0"
    return f"{v:.3g}"


def _element_line(e: ElementRecord) -> str:
    if e.status == "error":
        return f"    {e.label:<24} ERROR  {e.reason}"
    moved = "" if e.moved is None else (f"; DEGENERATE: moves x by {_fmt(e.moved)}, no evidence" if e.degenerate
                                        else f"; moves x by {_fmt(e.moved)}")
    return (
        f"    {e.label:<24} {e.status:<6} rel_max {_fmt(e.rel_max)} ({_fmt(e.eps_units)} eps), "
        f"rel_norm {_fmt(e.rel_norm)}, abs_max {_fmt(e.abs_max)}, {_fmt(e.ratio)}x allowed{moved}"
    )


def _coverage_lines(result: CheckResult) -> list[str]:
    degenerate = sum(1 for e in result.elements if e.degenerate)
    lines = [f"  evidence: {result.informative} informative element(s) of {len(result.elements)}"
             + (f"; {degenerate} degenerate (leave the input unchanged: counted only if they fail)" if degenerate else "")]
    c = result.coverage
    if c:
        gens = ", ".join(f"{g['label']} {'yes' if g['covered'] else 'NO'}" for g in c.get("generators") or [])
        sub = (f"; the informative elements generate {c['generated']} of its {c.get('order')} elements"
               if c.get("generated") is not None else "")
        lines.append(f"  coverage: group {c['group']} checked ({c['elements']}); covered: {gens or 'n/a'}{sub}")
    return lines


def format_result(result: CheckResult | TraceResult, max_elements: int = 12) -> str:
    """A readable, actionable account of ``result``: the worst element, its output index, its error
    against the tolerance and the reason for that tolerance, exact and approximate elements
    separately, the float64 verdict when computed, and a hint on what to do. A
    :class:`~eqcheck.results.layers.TraceResult` is formatted by :func:`format_trace`."""
    if isinstance(result, TraceResult):
        return format_trace(result)
    lines = [
        f"equivariance check {result.name!r}: {result.status.upper()}",
        f"  identity checked: f(rho_in(g) x) == rho_out(g) f(x); group {result.group}, "
        f"in {result.in_action}, out {result.out_action}, {result.dtype}, mode {result.mode}",
    ]
    if result.reason:
        lines.append(f"  reason: {result.reason}")
    if result.elements:
        lines.extend(_coverage_lines(result))
    w = result.worst
    if w is not None and w.status != "error" and w.tolerance is not None:
        judged = "rel_max" if w.tolerance.metric == "max" else "rel_norm"
        lines.append(
            f"  worst: {w.label} ({'exact' if w.exact else 'approximate'} element) at output index "
            f"{w.worst_index}: {judged} {_fmt(w.measure)} = {_fmt(w.ratio)}x what the tolerance allows "
            f"(abs_max {_fmt(w.abs_max)}, {_fmt(w.eps_units)} eps)"
        )
        if w.worst_field is not None:
            lines[-1] += f", field {w.worst_field!r}"
        lines.append(f"  tolerance: {w.tolerance.why}")
    for exact in (True, False):
        els = [e for e in result.elements if e.exact == exact]
        if not els:
            continue
        bad = sum(1 for e in els if e.status != "passed")
        lines.append(f"  {'exact' if exact else 'approximate'} elements: {len(els)}, {bad} not passed")
        shown = sorted(els, key=lambda e: -(e.ratio or 0) if e.status != "error" else -math.inf)
        for e in shown[:max_elements]:
            lines.append(_element_line(e))
        if len(els) > max_elements:
            lines.append(f"    ... {len(els) - max_elements} more")
    lines.extend(_field_lines(result))
    p = result.precision
    if p is not None:
        lines.append(
            f"  float32 vs float64: {_fmt(p.float32_rel)} vs {_fmt(p.float64_rel)} (ratio {_fmt(p.ratio)}): "
            f"verdict {p.verdict}" + (f" [{p.basis}]" if p.basis else "") + (f"; {p.reason}" if p.reason else "")
        )
    text = hint(result)
    if text:
        lines.append(f"  hint: {text}")
    return "\n".join(lines)


def hint(result: CheckResult) -> str:
    """What to do next about a result that did not pass ("" for a pass)."""
    if result.status == "passed":
        return ""
    if result.group_elements:
        ident = [e for g, e in zip(result.group_elements, result.elements) if g.is_identity]
    else:  # read back from JSON
        ident = [e for e in result.elements if e.radians == 0.0 and e.exact]
    if any(e.status == "failed" for e in ident):
        return ("it fails even at the identity: f is not deterministic (dropout? batch statistics?) "
                "or an action is not the identity at the identity element")
    ex = result.exact_elements
    ap = result.approximate_elements
    if ex and all(e.passed for e in ex) and any(not e.passed for e in ap):
        return ("only approximate (interpolated) elements fail: this may be the interpolation of the "
                "action, not the model; check the float64 verdict, or set approx_rtol to your "
                "network's known interpolation floor")
    p = result.precision
    if p is not None and p.verdict == "rounding":
        return "the error shrinks in float64: it is rounding; loosen rtol for this dtype"
    blame = _blame_hint(result)
    if p is not None and p.verdict == "structural":
        return "the error does not shrink in float64: the model breaks equivariance" + (f"; {blame}" if blame else "")
    if result.status == "failed":
        return blame
    return ""


def _blame_hint(result: CheckResult) -> str:
    """Where to look next, by what a trace of the model could do (``result.blame``)."""
    worst = result.worst
    at = f", g=<{worst.label}>" if worst is not None else ", g"
    if result.blame == "ready":
        return f"run trace_equivariance(model, x{at}) to find the first layer that breaks"
    if result.blame == "undeclared":
        return ("to find the layer that breaks it, declare the model's layers with eqcheck.declare(layer, in_rep, "
                "out_rep) (or give them in_rep / out_rep, escnn in_type / out_type, e3nn irreps_in / irreps_out), "
                "then run trace_equivariance(model, x, g)")
    return ""


def _layer_line(layer: LayerRecord) -> str:
    local = "" if layer.local_status is None else (
        f", alone: {layer.local_status} ({_fmt(layer.local_rel_error)})")
    if layer.status == "error":
        return f"    {layer.module:<28} ERROR  {layer.reason}"
    return (f"    {layer.module:<28} {layer.status:<6} rel_max {_fmt(layer.rel_error)}, rel_norm "
            f"{_fmt(layer.rel_norm)} [{layer.kind or 'declared'}: {layer.out_action}]{local}")


def format_trace(trace: TraceResult, max_layers: int = 40) -> str:
    """A readable account of a per-layer trace: status, the first layer that breaks, every compared
    layer in the order it finished (accumulated error, the module alone), what was skipped."""
    lines = [f"equivariance trace {trace.name!r} at {trace.element}: {trace.status.upper()} ({trace.dtype})"]
    if trace.reason:
        lines.append(f"  reason: {trace.reason}")
    if trace.first_failure is not None:
        first = trace.layer(trace.first_failure)
        what = "raises or returns NaN" if first.status == "error" else "is the first to break equivariance"
        lines.append(f"  first failure: {trace.first_failure} {what}" + (f": {first.reason}" if first.reason else ""))
        if first.status == "failed" and first.local_status == "passed":
            lines.append(f"  note: {trace.first_failure} alone is equivariant on its own input, so that input was "
                         f"already broken by code that is not a declared layer (the parent's forward between the "
                         f"last passing layer and it)")
    if trace.layers:
        lines.append(f"  layers compared: {len(trace.layers)} (accumulated error from the input to each output)")
        lines.extend(_layer_line(l) for l in trace.layers[:max_layers])
        if len(trace.layers) > max_layers:
            lines.append(f"    ... {len(trace.layers) - max_layers} more")
    if trace.skipped:
        shown: Any = ", ".join(trace.skipped[:8]) + (" ..." if len(trace.skipped) > 8 else "")
        lines.append(f"  not compared (nothing declared): {len(trace.skipped)}: {shown}")
    return "\n".join(lines)


def _field_lines(result: CheckResult) -> list[str]:
    summary = result.field_summary()
    if not summary:
        return []
    lines = [f"  fields (each against its own scale, worst over {len(result.elements)} elements):"]
    for name, s in summary.items():
        status = "passed" if s["failed"] == 0 else f"{s['failed']} of {s['count']} elements not passed"
        lines.append(
            f"    {name:<22} {status}: rel_max {_fmt(s['rel_max'])}, rel_norm {_fmt(s['rel_norm'])}, "
            f"abs_max {_fmt(s['abs_max'])}, {_fmt(s['ratio'])}x allowed (worst at {s['worst']})"
        )
    return lines
