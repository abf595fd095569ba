"""Per-layer blame: which module of a model is the first to break equivariance?

:func:`trace_equivariance` runs the model on ``x`` and on ``g.x`` with forward hooks on every
submodule. For each module ``m`` whose output representation is known it compares, at ``m``'s
output,

.. math::  m_{\\le}(\\rho_\\mathrm{in}(g)\\, x) \\quad\\text{against}\\quad \\rho_m(g)\\, m_{\\le}(x),

where ``m_<=`` is the model up to and including ``m`` (the error accumulated so far: ``rel_error``),
and, when the module's input representation is known too, the module alone on its own recorded
input ``h``: ``m(rho_in_m(g) h)`` against ``rho_m(g) m(h)`` (``local_rel_error``). Layers are listed
in the order they finished; ``first_failure`` is the first whose accumulated error is beyond its
tolerance (or that raised / returned NaN). Since an equivariant prefix followed by an equivariant
module stays equivariant, that module is the first to break.

A module's representations are read from escnn's ``in_type`` / ``out_type`` (any
``EquivariantModule``, so ``SequentialModule`` stacks need no declaration) or from ``in_rep`` /
``out_rep`` attributes (an eqcheck Action, an eqcheck Representation or an emlp Rep: the
declaration of eqhand's stages, docs/EQCHECK_API.md; a plain module may also carry an escnn
``in_type`` / ``out_type``). Bare representations act on the trailing axes of the module's tensors
that flatten to their dimension (``954 * V`` on ``(B, 954, 3)``). Elements of C_N reach SO(2)/SO(3) stages by
the canonical embedding. Modules without a declaration are run but not compared (``skipped``).
"""

from __future__ import annotations

from typing import Any

import torch

from eqcheck.results import recorder as collect
from eqcheck.check.declarations import as_action, first_declared
from eqcheck.check.measure import measure_error, round_trip
from eqcheck.util.runtime import (
    caller,
    exception_text,
    is_escnn_module,
    module_device,
    module_dtype,
    module_mode,
    name_of,
    safe_deepcopy,
    walk,
)
from eqcheck.util.trees import cast, fields_of, first_float_dtype, named_parts, nonfinite, parts, unwrap
from eqcheck.errors import EqcheckError, InvalidArgument, check_one_of
from eqcheck.results.checks import LayerError, TraceResult
from eqcheck.check.tolerance import dtype_name, tolerance_for

__all__ = ["trace_equivariance", "declared_actions"]


def declared_actions(module: torch.nn.Module, inp: Any = None, out: Any = None) -> tuple[Any, Any, str]:
    """``(in_action or None, out_action or None, kind)`` read from a module's declarations; bare
    representations act on the trailing axes of ``inp`` / ``out`` that flatten to their dimension.

    ``kind`` is ``"escnn"``, ``"declared"`` or ``""`` (nothing known). Raises
    :class:`~eqcheck.errors.InvalidArgument` when a declaration exists but is not understood.
    """
    if is_escnn_module(module):
        return as_action(module.in_type, "in_type"), as_action(module.out_type, "out_type"), "escnn"
    out_rep = first_declared(module, ("out_rep", "out_type"))
    if out_rep is None:
        return None, None, ""
    in_rep = first_declared(module, ("in_rep", "in_type"))
    first = (out if fields_of(out) is not None else parts(out)[0]) if out is not None else None
    ia = None if in_rep is None else as_action(in_rep, "in_rep", like=inp)
    return ia, as_action(out_rep, "out_rep", like=first), "declared"


class _Recorder:
    """Forward hooks that keep, per module name, the (input, output) of each call, in finish order."""

    def __init__(self, names: dict[int, tuple[torch.nn.Module, str]], keep: set[str]):
        self.names, self.keep = names, keep
        self.calls: dict[str, list[tuple[Any, Any]]] = {}
        self.order: list[str] = []
        self.ran: list[str] = []
        self.stack: list[str] = []
        self.handles: list[Any] = []

    def attach(self) -> None:
        for m, n in self.names.values():
            self.handles.append(m.register_forward_pre_hook(self._pre))
            self.handles.append(m.register_forward_hook(self._post))

    def detach(self) -> None:
        for h in self.handles:
            h.remove()
        self.handles.clear()

    def _pre(self, module: torch.nn.Module, args: tuple[Any, ...]) -> None:
        self.stack.append(self.names[id(module)][1])

    def _post(self, module: torch.nn.Module, args: tuple[Any, ...], output: Any) -> None:
        name = self.names[id(module)][1]
        if self.stack and self.stack[-1] == name:
            self.stack.pop()
        if name not in self.ran:
            self.ran.append(name)
        if name in self.keep:
            inp = unwrap(args[0]) if args else None
            self.calls.setdefault(name, []).append((inp, unwrap(output)))
            if name not in self.order:
                self.order.append(name)


def trace_equivariance(
    model: torch.nn.Module,
    x: Any,
    g: Any,
    *,
    in_action: Any = None,
    dtype: Any = None,
    mode: str = "eval",
    atol: float | None = None,
    rtol: float | None = None,
    approx_atol: float | None = None,
    approx_rtol: float | None = None,
    local: bool = True,
    name: str | None = None,
    model_name: str | None = None,
    record: bool = True,
) -> TraceResult:
    """Compare every declared module's output on ``g.x`` with ``g`` applied to its output on ``x``.

    **Arguments:**

    - ``model``: an ``nn.Module`` (an escnn stack, or a plain module whose stages declare
      ``in_rep`` / ``out_rep``).
    - ``x``: the input, a tensor ``(B, ...)`` (or a ``GeometricTensor``).
    - ``g``: one group element (of the input action's group, or one that embeds into it).
    - ``in_action``: the action on ``x``; default from the model's ``in_type`` / ``in_rep``.
    - ``dtype``: run a deep copy of the model in this dtype (never cast in place); default: the
      plugin's ``--eqcheck-dtype`` if set, else the dtype of ``x``.
    - ``mode``: ``"eval"`` (default), ``"train"`` or ``"as_is"``; restored afterwards.
    - ``atol`` ... ``approx_rtol``: tolerance overrides, as in :func:`eqcheck.check_equivariance`.
      An element that acts approximately on the model's input or on a module's output gets the
      approximate tolerance at that module.
    - ``local``: also check each module alone on its recorded input (needs its input action).

    Returns a :class:`~eqcheck.results.checks.TraceResult`: layers in the order they finished, with
    ``rel_error`` (``rel_max`` of the accumulated error), ``rel_norm``, ``local_rel_error``, status,
    tolerance, and ``first_failure``.
    """
    check_one_of(mode, ("eval", "train", "as_is"), "mode")
    if not isinstance(model, torch.nn.Module):
        raise InvalidArgument(f"model must be a torch.nn.Module, got {type(model).__name__}")
    in_action = _input_action(model, in_action)
    try:
        g = in_action.group.coerce(g)
    except EqcheckError as e:
        raise InvalidArgument(f"g: {e}") from None
    x = unwrap(x)
    if dtype is None:
        dtype = collect.get_default("dtype")  # the plugin's --eqcheck-dtype, if set
    tdtype = first_float_dtype(x) if dtype is None else getattr(torch, dtype_name(dtype))
    if not isinstance(tdtype, torch.dtype) or not tdtype.is_floating_point:
        raise InvalidArgument(f"dtype must be a floating-point torch dtype (or x floating), got dtype={dtype!r}")
    run = model
    if module_dtype(model) not in (None, tdtype) or mode == "train":
        run = safe_deepcopy(model)
        if module_dtype(run) not in (None, tdtype):
            run = run.to(tdtype)
    x = cast(x, tdtype, module_device(run))
    if sum(t.numel() for _, t in named_parts(x)) == 0:
        raise InvalidArgument(
            "x has no entries (an empty batch or zero-size tensors): a trace on nothing blames nothing; "
            "pass at least one sample"
        )
    in_action.validate(x)
    x = in_action.mask(x)
    dname = dtype_name(tdtype)
    input_exact = bool(in_action.is_exact(g))
    input_floor = 0.0 if input_exact else round_trip(in_action, g, x, in_action(g, x))

    names: dict[int, tuple[torch.nn.Module, str]] = {}  # by id: escnn's __hash__ is slow
    modules: dict[str, torch.nn.Module] = {}
    declared: dict[str, tuple[Any, Any, str]] = {}
    problems: dict[str, str] = {}
    for n, m in walk(run):
        n = n or "(model)"
        names[id(m)] = (m, n)
        modules[n] = m
        try:
            ia, oa, kind = declared_actions(m)
        except EqcheckError as e:
            problems[n] = f"declaration not understood: {e}"
            continue
        if oa is not None:
            declared[n] = (ia, oa, kind)

    res = TraceResult(name=name or f"{type(model).__name__}, {g.label}", element=g.label, dtype=dname,
                      model=model_name)
    call = caller(run)
    runs: dict[str, _Recorder] = {}
    failed_run: dict[str, str] = {}
    with module_mode(run, mode), torch.no_grad():
        for which, inp in (("x", x), ("gx", None)):
            rec = _Recorder(names, set(declared))
            rec.attach()
            try:
                if inp is None:
                    inp = in_action(g, x)
                call(inp)
            except Exception as e:  # noqa: BLE001 - a failing model is a result
                culprit = rec.stack[-1] if rec.stack else "(model)"
                failed_run[which] = culprit
                failed_run[which + "_reason"] = f"the run on {'g.x' if which == 'gx' else 'x'} raised in {culprit}: {exception_text(e)}"
            finally:
                rec.detach()
            runs[which] = rec
        rx, rgx = runs["x"], runs["gx"]
        for n in rx.order:
            inp0, out0 = rx.calls[n][0]
            try:  # refit bare representations to the tensors this module really sees
                ia, oa, kind = declared_actions(modules[n], inp0, out0)
            except Exception:  # noqa: BLE001 - keep the unfitted declaration; the comparison reports
                ia, oa, kind = declared[n]
            layer = LayerError(module=n, kind=kind, status="passed", out_action=name_of(oa))
            res.layers.append(layer)
            exact = input_exact and bool(oa.is_exact(g))
            layer.exact = exact
            over = dict(atol=atol, rtol=rtol) if exact else dict(atol=approx_atol, rtol=approx_rtol)
            how = "exact on the input and at this output" if exact else "interpolated on the input or at this output"
            layer.tolerance = tolerance_for(dname, exact, how=how, **over)
            out_x = rx.calls[n][0][1]
            if n not in rgx.calls:
                layer.status = "error"
                layer.reason = failed_run.get("gx_reason", "the module did not run on g.x")
                continue
            out_gx = rgx.calls[n][0][1]
            try:
                bad = nonfinite(named_parts(out_gx)) or nonfinite(named_parts(out_x))
                if bad:
                    layer.status, layer.reason = "error", f"output not finite: {bad}"
                    continue
                b = oa(g, out_x)
                a = oa.mask(out_gx)
                if not exact:  # the interpolation of the data bounds what a correct prefix can do
                    floor = input_floor + round_trip(oa, g, out_x, b)
                    layer.tolerance = tolerance_for(dname, exact, how=how, interpolation_floor=floor, **over)
                figs = measure_error(a, b, dname, layer.tolerance)
            except Exception as e:  # noqa: BLE001
                layer.status, layer.reason = "error", f"comparing at this output failed: {exception_text(e)}"
                continue
            layer.rel_error, layer.rel_norm, layer.abs_error = figs["rel_max"], figs["rel_norm"], figs["abs_max"]
            layer.fields = figs["fields"]
            layer.status = "passed" if figs["passed"] else "failed"
            if local and ia is not None:
                _local(modules[n], rx.calls[n][0], ia, oa, g, dname, dict(atol=atol, rtol=rtol),
                       dict(atol=approx_atol, rtol=approx_rtol), layer)
        for n, why in problems.items():
            res.layers.append(LayerError(module=n, kind="declared", status="error", reason=why))
    for which in ("x", "gx"):
        culprit = failed_run.get(which)
        if culprit is not None and all(l.module != culprit for l in res.layers):
            res.layers.append(LayerError(module=culprit, kind="", status="error",
                                         reason=failed_run[which + "_reason"]))
    res.skipped = [n for n in rx.ran if n not in declared and n not in problems]
    res.first_failure = next((l.module for l in res.layers if l.status in ("failed", "error")), None)
    if record:
        collect.record(res)
    return res


def _input_action(model: torch.nn.Module, in_action: Any) -> Any:
    if in_action is not None:
        return as_action(in_action, "in_action")
    for a in ("in_type", "in_rep"):
        decl = getattr(model, a, None)
        if decl is not None:
            return as_action(decl, a)
    raise InvalidArgument(
        f"in_action is missing: pass in_action=... (an eqcheck Action), or give {type(model).__name__} "
        "an escnn `in_type` or an `in_rep` attribute"
    )


def _local(module: torch.nn.Module, io: tuple[Any, Any], ia: Any, oa: Any, g: Any, dname: str,
           exact_over: dict[str, Any], approx_over: dict[str, Any], layer: LayerError) -> None:
    """The module alone: ``module(ia(g, h))`` against ``oa(g, module(h))`` for its recorded
    ``(h, module(h))``; sets ``layer.local_rel_error`` and ``layer.local_status``."""
    h, y = io
    try:
        exact = bool(ia.is_exact(g)) and bool(oa.is_exact(g))
        gh = ia(g, h)
        a = oa.mask(caller(module)(gh))
        b = oa(g, y)
        floor = None if exact else round_trip(ia, g, h, gh) + round_trip(oa, g, y, b)
        tol = tolerance_for(dname, exact, interpolation_floor=floor, **(exact_over if exact else approx_over))
        figs = measure_error(a, b, dname, tol)
    except Exception as e:  # noqa: BLE001 - the local figure is extra; the accumulated one stands
        layer.local_status = "error"
        layer.reason = (layer.reason + "; " if layer.reason else "") + f"local check: {exception_text(e)}"
        return
    layer.local_rel_error = figs["rel_max"]
    layer.local_status = "passed" if figs["passed"] else "failed"
