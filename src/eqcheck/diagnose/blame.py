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

A module's representations are read as the checks read them
(:func:`eqcheck.check.declarations.module_declarations`): ``eqcheck.declare(module, in_rep,
out_rep)``, escnn's ``in_type`` / ``out_type`` (any ``EquivariantModule``, so ``SequentialModule``
stacks need no declaration), ``in_rep`` / ``out_rep`` attributes (eqhand's stages), e3nn's
``irreps_in`` / ``irreps_out`` (so an e3nn model is blamed down to its ``Linear``, ``Gate`` and
tensor products, each called with its own arguments: ``m(x1, x2)``), emlp's ``rep_in`` /
``rep_out``. ``out_action=`` declares the model's own output. Bare representations act on the
trailing axes of the module's tensors that flatten to their dimension (``954 * V`` on
``(B, 954, 3)``). Elements of C_N reach SO(2)/SO(3) stages by the canonical embedding. Modules
without a declaration are run but not compared (``skipped``); a model where nothing is declared
gives status ``"untested"`` with the ways to declare.
"""

from __future__ import annotations

from typing import Any

import torch

from eqcheck.check.declarations import as_action, is_composite, module_declarations
from eqcheck.check.measure import measure_error, round_trip
from eqcheck.check.plan import Plan, entry_settings, prepare, record
from eqcheck.check.settings import CheckSettings
from eqcheck.check.tolerance import tolerance_for
from eqcheck.errors import EqcheckError, InvalidArgument
from eqcheck.results.checks import LayerRecord, TraceResult
from eqcheck.results.figures import verdict
from eqcheck.results.layers import fields_from_figures
from eqcheck.util.runtime import caller, exception_text, module_mode, name_of, walk
from eqcheck.util.trees import fields_of, named_parts, nonfinite, parts, unwrap

__all__ = ["trace_equivariance", "declared_actions", "fitted", "NOTHING_DECLARED"]


def declared_actions(module: Any, inp: Any = None, out: Any = None) -> tuple[Any, Any, str]:
    """``(in_action or None, out_action or None, kind)`` read from a module's declarations
    (:func:`~eqcheck.check.declarations.module_declarations`); bare representations act on the
    trailing axes of ``inp`` / ``out`` that flatten to their dimension.

    ``kind`` names where they were read (``"declare"``, ``"escnn"``, ``"attributes"``, ``"e3nn"``,
    ``"emlp"``) or is ``""`` (nothing known). Raises :class:`~eqcheck.errors.InvalidArgument` when a
    declaration exists but is not understood.
    """
    found = module_declarations(module)
    if found is None:
        return None, None, ""
    ia = None if found.in_rep is None else as_action(found.in_rep, "in_rep", like=inp)
    return ia, fitted(found.out_rep, out, "out_rep"), found.source


def fitted(decl: Any, out: Any, what: str) -> Any:
    """The action of an output declaration, fitted to the output ``out`` when it is known."""
    like = None
    if out is not None:
        like = out if (is_composite(decl) or fields_of(out) is not None) else parts(out)[0]
    return as_action(decl, what, like=like)


class _Recorder:
    """Forward hooks that keep, per module name, the (input, output) of each call, in finish order;
    the input is the one argument, or the tuple of them (``m(x1, x2)``)."""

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
            inp = None if not args else unwrap(args[0]) if len(args) == 1 else tuple(unwrap(a) for a in args)
            self.calls.setdefault(name, []).append((inp, unwrap(output)))
            if name not in self.order:
                self.order.append(name)


def trace_equivariance(module: torch.nn.Module, x: Any = None, g: Any = None, *, in_action: Any = None,
                       out_action: Any = None, local: bool = True, settings: CheckSettings | None = None,
                       **options: Any) -> TraceResult:
    """Compare every declared module's output on ``g.x`` with ``g`` applied to its output on ``x``.

    **Arguments:**

    - ``module``: the ``nn.Module`` to trace (an escnn stack, an e3nn model, a plain module whose
      layers are declared with ``eqcheck.declare`` or carry ``in_rep`` / ``out_rep``); round two
      called it ``model`` (positional use is unchanged).
    - ``x``: the input, a tensor ``(B, ...)`` (or a ``GeometricTensor``); None: drawn from the input
      action, seeded, as :func:`eqcheck.check_equivariance` draws it.
    - ``g``: one group element (of the input action's group, or one that embeds into it); None: the
      worst element of a default check of the module (its output must then be declared or given).
    - ``in_action``: the action on ``x``; default: the module's own declaration.
    - ``out_action``: the action on the module's output: the module itself is then a layer
      (``"(model)"``), compared like the others.
    - ``local``: also check each module alone on its recorded input (needs its input action).
    - ``settings``: a :class:`~eqcheck.check.settings.CheckSettings`; keyword options beside it
      override its fields, as in :func:`eqcheck.check_equivariance`. A trace reads ``dtype`` (run a
      deep copy in this dtype, never cast in place; default: the plugin's ``--eqcheck-dtype`` if set,
      else the dtype of ``x``), ``mode`` (``"eval"``, ``"train"`` or ``"as_is"``; restored
      afterwards), ``atol`` ... ``approx_rtol`` (an element that acts approximately on the input or
      on a module's output gets the approximate tolerance at that module), ``record`` and the labels
      ``name`` and ``model`` (a string; round two's ``model_name=`` still works).

    Returns a :class:`~eqcheck.results.checks.TraceResult`: layers in the order they finished, with
    ``rel_error`` (``rel_max`` of the accumulated error), ``rel_norm``, ``local_rel_error``, status,
    tolerance, ``first_failure``, and the trace's own ``status`` (``"untested"``, with the ways to
    declare, when nothing in the module declares its output).
    """
    if not isinstance(module, torch.nn.Module):
        raise InvalidArgument(f"model must be a torch.nn.Module, got {type(module).__name__}")
    s = entry_settings(settings, options)
    plan = prepare(module, x, s, in_action=in_action, sides=("in",), what="trace")
    g = _element(module, x, g, plan, out_action, s)
    res = TraceResult(name=s.labels.name or f"{type(module).__name__}, {g.label}", element=g.label,
                      dtype=plan.dname, model=s.labels.model)
    names, modules, declared, problems = _declared_modules(plan.run, out_action, plan.in_action)
    if not declared and not problems:
        res.status, res.reason, res.skipped = "untested", NOTHING_DECLARED.format(model=type(module).__name__), list(modules)
        return record(res, s)
    with module_mode(plan.run, s.mode), torch.no_grad():
        rx, rgx, failed_run = _two_runs(plan, g, names, set(declared))
        input_floor = None if plan.in_action.is_exact(g) else round_trip(plan.in_action, g, plan.x,
                                                                        plan.in_action(g, plan.x))
        for n in rx.order:
            layer, ia, oa = _compare_at(n, modules[n], declared[n], (rx, rgx, failed_run), g, plan, input_floor)
            res.layers.append(layer)
            if local and ia is not None and layer.status != "error":  # compared: now the module alone
                _local(modules[n], rx.calls[n][0], ia, oa, g, plan, layer)
        for n, why in problems.items():
            res.layers.append(LayerRecord(module=n, kind="declared", status="error", reason=why))
    for which in ("x", "gx"):
        culprit = failed_run.get(which)
        if culprit is not None and all(l.module != culprit for l in res.layers):
            res.layers.append(LayerRecord(module=culprit, kind="", status="error",
                                          reason=failed_run[which + "_reason"]))
    res.skipped = [n for n in rx.ran if n not in declared and n not in problems]
    res.first_failure = next((l.module for l in res.layers if l.status in ("failed", "error")), None)
    res.status, res.reason = _status(res, failed_run)
    return record(res, s)


#: The reason of a trace of a model where nothing declares its output.
NOTHING_DECLARED = (
    "nothing in {model} declares how its output transforms, so no layer can be compared or blamed. To "
    "declare a layer, call eqcheck.declare(layer, in_rep, out_rep) on it (for the model's own output, pass "
    "out_action=...); the checks also read escnn in_type / out_type, in_rep / out_rep, e3nn irreps_in / "
    "irreps_out and emlp rep_in / rep_out"
)


def _element(module: Any, x: Any, g: Any, plan: Plan, out_action: Any, s: CheckSettings) -> Any:
    """``g`` in the input action's group; None: the worst element of a default check of ``module``."""
    if g is None:
        from eqcheck.check.api import check_equivariance  # the front door, only when asked to choose

        try:
            r = check_equivariance(module, x, plan.in_action, out_action, settings=s.replace(record=False))
        except EqcheckError as e:
            raise InvalidArgument(f"g is missing and cannot be chosen by a check of the module ({e}); "
                                  f"pass g=...") from None
        worst = max(zip(r.group_elements, r.elements), key=lambda p: p[1].ratio or 0.0, default=None)
        if worst is None:
            raise InvalidArgument(f"g is missing and the check of the module measured no element ({r.reason}); "
                                  f"pass g=...")
        return worst[0]
    try:
        return plan.in_action.group.coerce(g)
    except EqcheckError as e:
        raise InvalidArgument(f"g: {e}") from None


def _status(res: TraceResult, failed_run: dict[str, str]) -> tuple[str, str]:
    """The trace's status: its first failing layer's (failed / error); untested when no declared
    module ran; else passed."""
    if res.first_failure is not None:
        return res.layer(res.first_failure).status, ""
    if not res.layers:
        why = failed_run.get("x_reason", "no declared module ran")
        return "untested", f"no declared module ran on x ({why}); nothing was compared"
    return "passed", ""


def _declared_modules(run: torch.nn.Module, root_out: Any = None, in_act: Any = None) -> tuple[dict, dict, dict, dict]:
    """Every submodule by id (``names``) and by name (``modules``), the declared ones' actions
    (``declared``: ``(in, out, kind)``; the model itself ``(in_act, root_out, "given")`` when its
    output action is given) and the declarations not understood (``problems``)."""
    names: dict[int, tuple[torch.nn.Module, str]] = {}  # by id: escnn's __hash__ is slow
    modules: dict[str, torch.nn.Module] = {}
    declared: dict[str, tuple[Any, Any, str]] = {}
    problems: dict[str, str] = {}
    for n, m in walk(run):
        n = n or "(model)"
        names[id(m)] = (m, n)
        modules[n] = m
        if n == "(model)" and root_out is not None:
            if not is_composite(root_out):
                as_action(root_out, "out_action")  # refuse what cannot be read, now
            declared[n] = (in_act, root_out, "given")
            continue
        try:
            ia, oa, kind = declared_actions(m)
        except EqcheckError as e:
            problems[n] = f"declaration not understood: {e}"
            continue
        if oa is not None:
            declared[n] = (ia, oa, kind)
    return names, modules, declared, problems


def _two_runs(plan: Plan, g: Any, names: dict, keep: set[str]) -> tuple[_Recorder, _Recorder, dict[str, str]]:
    """The model on ``x`` and on ``g.x`` with hooks recording the kept modules; ``failed_run`` holds,
    for a run that raised (``"x"`` / ``"gx"``), the culprit module and the reason."""
    call = caller(plan.run)
    runs: dict[str, _Recorder] = {}
    failed_run: dict[str, str] = {}
    for which, inp in (("x", plan.x), ("gx", None)):
        rec = _Recorder(names, keep)
        rec.attach()
        try:
            if inp is None:
                inp = plan.in_action(g, plan.x)
            call(inp)
        except Exception as e:  # noqa: BLE001 - a failing model is a result
            culprit = rec.stack[-1] if rec.stack else "(model)"
            failed_run[which] = culprit
            failed_run[which + "_reason"] = (f"the run on {'g.x' if which == 'gx' else 'x'} raised in {culprit}: "
                                             f"{exception_text(e)}")
        finally:
            rec.detach()
        runs[which] = rec
    return runs["x"], runs["gx"], failed_run


def _compare_at(n: str, module: torch.nn.Module, unfitted: tuple[Any, Any, str], runs: tuple, g: Any,
                plan: Plan, input_floor: float | None) -> tuple[LayerRecord, Any, Any]:
    """The accumulated error at module ``n``'s output: ``layer, in action, out action`` (the
    actions fitted to the tensors the module really sees)."""
    rx, rgx, failed_run = runs
    inp0, out_x = rx.calls[n][0]
    if unfitted[2] == "given":  # out_action= of the model itself
        ia, oa, kind = unfitted[0], fitted(unfitted[1], out_x, "out_action"), "given"
    else:
        try:  # refit bare representations to the tensors this module really sees
            ia, oa, kind = declared_actions(module, inp0, out_x)
        except Exception:  # noqa: BLE001 - keep the unfitted declaration; the comparison reports
            ia, oa, kind = unfitted
    layer = LayerRecord(module=n, kind=kind, status="passed", out_action=name_of(oa))
    exact = layer.exact = input_floor is None and bool(oa.is_exact(g))
    over = plan.settings.tolerance_overrides(exact)
    how = "exact on the input and at this output" if exact else "interpolated on the input or at this output"
    layer.tolerance = tolerance_for(plan.dname, exact, how=how, **over)
    if n not in rgx.calls:
        layer.status = "error"
        layer.reason = failed_run.get("gx_reason", "the module did not run on g.x")
        return layer, ia, oa
    out_gx = rgx.calls[n][0][1]
    try:
        bad = nonfinite(named_parts(out_gx)) or nonfinite(named_parts(out_x))
        if bad:
            layer.status, layer.reason = "error", f"output not finite: {bad}"
            return layer, ia, oa
        b = oa(g, out_x)
        a = oa.mask(out_gx)
        if not exact:  # the interpolation of the data bounds what a correct prefix can do
            floor = (input_floor or 0.0) + round_trip(oa, g, out_x, b)
            layer.tolerance = tolerance_for(plan.dname, exact, how=how, interpolation_floor=floor, **over)
        figs = measure_error(a, b, plan.dname, layer.tolerance)
    except Exception as e:  # noqa: BLE001
        layer.status, layer.reason = "error", f"comparing at this output failed: {exception_text(e)}"
        return layer, ia, oa
    layer.rel_error, layer.rel_norm, layer.abs_error = figs.rel_max, figs.rel_norm, figs.abs_max
    layer.fields = fields_from_figures(figs)
    layer.status = verdict(figs.ratio)
    return layer, ia, oa


def _local(module: torch.nn.Module, io: tuple[Any, Any], ia: Any, oa: Any, g: Any, plan: Plan,
           layer: LayerRecord) -> None:
    """The module alone: ``module(ia(g, h))`` against ``oa(g, module(h))`` for its recorded
    ``(h, module(h))``; sets ``layer.local_rel_error`` and ``layer.local_status``."""
    h, y = io
    try:
        exact = bool(ia.is_exact(g)) and bool(oa.is_exact(g))
        gh = ia(g, h)
        a = oa.mask(caller(module)(gh))
        b = oa(g, y)
        floor = None if exact else round_trip(ia, g, h, gh) + round_trip(oa, g, y, b)
        tol = tolerance_for(plan.dname, exact, interpolation_floor=floor, **plan.settings.tolerance_overrides(exact))
        figs = measure_error(a, b, plan.dname, tol)
    except Exception as e:  # noqa: BLE001 - the local figure is extra; the accumulated one stands
        layer.local_status = "error"
        layer.reason = (layer.reason + "; " if layer.reason else "") + f"local check: {exception_text(e)}"
        return
    layer.local_rel_error = figs.rel_max
    layer.local_status = verdict(figs.ratio)
