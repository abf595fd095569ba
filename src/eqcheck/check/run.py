"""The check loop: measure ``f(rho_in(g) x)`` against ``rho_out(g) f(x)`` at each element ``g``.

:func:`run_check` is :func:`eqcheck.check_equivariance` without the extras (the float32/float64
verdict and recording, added by :mod:`eqcheck.check.api`). It never raises because of ``f``: a module
that raises, returns NaN/Inf, changes shape or structure gives status ``"error"`` with the reason,
and the other elements are still measured. It never passes on nothing either:

* empty inputs are refused (:class:`~eqcheck.errors.InvalidArgument`);
* an output with no entries, train-mode dropout (unless reseeded), batch statistics on a batch
  that is not a group orbit, and outputs that are exactly zero on both sides at every element
  give ``"untested"``, with the reason.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import torch

from eqcheck.results import recorder as collect
from eqcheck.check.declarations import as_action, exactness, infer_declarations, is_declaration
from eqcheck.check.elements import choose_elements
from eqcheck.errors import EqcheckError, InvalidArgument
from eqcheck.check.measure import all_zero, measure_error, round_trip
from eqcheck.results.checks import CheckResult, ElementError
from eqcheck.util.runtime import (
    batch_statistics_layers,
    caller,
    exception_text,
    fn_name,
    module_device,
    module_dtype,
    module_mode,
    name_of,
    safe_deepcopy,
    seeded,
    stochastic_layers,
)
from eqcheck.check.settings import CheckSettings
from eqcheck.check.tolerance import dtype_name, tolerance_for
from eqcheck.util.trees import cast, first_float_dtype, named_parts, nonfinite, unwrap

__all__ = ["Plan", "prepare", "run_check"]


@dataclasses.dataclass
class Plan:
    """A check ready to run: the callable actually run (the module, or a cast / train-mode deep
    copy), the validated input ``x``, the two actions (``refit``: the bare output declaration to
    fit to ``f(x)``), the elements, the result being filled, and the module's own dtype."""

    run: Any
    x: Any
    in_action: Any
    out_action: Any
    refit: Any
    elements: list[Any]
    result: CheckResult
    built_in: torch.dtype | None
    in_decl: Any
    out_decl: Any


def _dtype(settings: CheckSettings, x: Any) -> torch.dtype:
    name = settings.dtype if settings.dtype is not None else collect.get_default("dtype")
    if name is None:
        found = first_float_dtype(x)
        if found is None:
            raise InvalidArgument(
                "inputs hold no floating-point tensor, so the dtype is unknown; pass dtype=torch.float32"
            )
        return found
    t = getattr(torch, dtype_name(name), None)
    if not isinstance(t, torch.dtype) or not t.is_floating_point:
        raise InvalidArgument(f"dtype must be a floating-point torch dtype, got dtype={name!r}")
    return t


def _entries(x: Any) -> int | None:
    try:
        return sum(t.numel() for _, t in named_parts(x))
    except EqcheckError:
        return None  # not a tree of tensors (e.g. a custom object): the action validates it


def prepare(fn: Any, inputs: Any, in_action: Any, out_action: Any, elements: Any,
            settings: CheckSettings) -> Plan:
    """Validate everything and build the :class:`Plan` (bad arguments raise here, at once)."""
    in_decl, out_decl = infer_declarations(fn, in_action, out_action)
    x = unwrap(inputs)
    in_act = as_action(in_decl, "in_action", like=x)
    out_act = as_action(out_decl, "out_action")  # refitted to the output for bare declarations
    group = in_act.group
    seed = collect.get_default("seed") if settings.seed is None else settings.seed
    tdtype = _dtype(settings, x)
    n = _entries(x)
    if n == 0:
        raise InvalidArgument(
            "inputs have no entries (an empty batch or zero-size tensors): a check on nothing measures "
            "nothing and cannot pass; pass at least one sample, e.g. x[:1] of a non-empty batch"
        )
    els = choose_elements(group, elements, settings.n_samples, seed)
    res = CheckResult(
        name=settings.name or f"{fn_name(fn)}: {name_of(in_act)} -> {name_of(out_act)}",
        group=group.name, in_action=name_of(in_act), out_action=name_of(out_act),
        dtype=dtype_name(tdtype), status="passed", model=settings.model, stage=settings.stage,
        mode=settings.mode, seed=seed, expected=settings.expected,
    )
    run, built_in = fn, None
    if isinstance(fn, torch.nn.Module):
        built_in = module_dtype(fn)
        needs_cast = built_in not in (None, tdtype)
        if needs_cast or settings.mode == "train":
            try:
                run = safe_deepcopy(fn)
            except Exception as e:  # noqa: BLE001 - say what to do instead
                why = f"to run it in {res.dtype}" if needs_cast else "to run it in train mode without touching it"
                raise EqcheckError(
                    f"cannot deep-copy {type(fn).__name__} {why}: {type(e).__name__}: {e}. Pass a module "
                    f"already in {res.dtype} (and dtype=None), or mode='eval'"
                ) from e
            if needs_cast:
                run = run.to(tdtype)
    x = cast(x, tdtype, module_device(run))
    in_act.validate(x)
    x = in_act.mask(x)  # a masked action works on masked data: both sides see the same input
    refit = out_decl if is_declaration(out_decl) else None
    return Plan(run, x, in_act, out_act, refit, els, res, built_in, in_decl, out_decl)


def _untested(res: CheckResult, reason: str) -> CheckResult:
    res.status, res.reason = "untested", reason
    return res


def _gate(plan: Plan, settings: CheckSettings) -> tuple[int | None, str]:
    """The reseeding needed (dropout, ``stochastic="seeded"``), or an untested reason; replaces
    ``plan.x`` by its group orbit for batch statistics."""
    group = plan.in_action.group
    dropout = stochastic_layers(plan.run)
    reseed = None
    if dropout:
        if settings.stochastic == "untested":
            return None, (
                f"stochastic: {', '.join(dropout)} drop(s) at random in train mode, so f(g.x) and "
                "g.f(x) use different masks; check in mode='eval', or pass stochastic='seeded' to "
                "reseed torch identically before every call"
            )
        reseed = plan.result.seed
    batch_stats = batch_statistics_layers(plan.run)
    if batch_stats:
        x = plan.x
        if settings.orbit_batch is False or not group.is_finite or not isinstance(x, torch.Tensor):
            why = ("orbit_batch=False" if settings.orbit_batch is False else
                   f"{group.name} is infinite" if not group.is_finite else "the inputs are not one tensor")
            return None, (
                f"batch statistics in {', '.join(batch_stats)}: f(g.x) depends on the rest "
                f"of the batch, so a check on a non-orbit batch proves nothing ({why}). Check in "
                "mode='eval', or on an orbit batch (orbit_batch=True with a finite group)"
            )
        plan.x = torch.cat([plan.in_action(h, x) for h in group.elements()], dim=0)
        plan.result.reason = (f"batch statistics in {', '.join(batch_stats)}: checked on an orbit batch of "
                              f"{plan.x.shape[0]} (the inputs under all of {group.name})")
    return reseed, ""


def _element(plan: Plan, settings: CheckSettings, forward: Any, y: Any, g: Any) -> tuple[ElementError, bool]:
    """Measure one element; returns its :class:`ElementError` and whether every field was exactly
    zero on both sides."""
    in_action, out_action, res = plan.in_action, plan.out_action, plan.result
    exact, how = exactness(in_action, out_action, g)
    e = ElementError(label=g.label, radians=g.radians, exact=exact, status="passed")
    over = settings.tolerance_overrides(exact)
    try:
        xg = in_action(g, plan.x)
        b = out_action(g, y)
        floor = None if exact else round_trip(in_action, g, plan.x, xg) + round_trip(out_action, g, y, b)
    except Exception as exc:  # noqa: BLE001
        e.tolerance = tolerance_for(res.dtype, exact, how=how, built_in=plan.built_in, **over)
        e.status, e.reason = "error", f"applying the action raised {exception_text(exc)}"
        return e, False
    tol = e.tolerance = tolerance_for(res.dtype, exact, how=how, interpolation_floor=floor,
                                      built_in=plan.built_in, **over)
    try:
        a = out_action.mask(forward(xg))
        a_parts = named_parts(a)
    except Exception as exc:  # noqa: BLE001
        e.status, e.reason = "error", f"f(g.x) raised {exception_text(exc)}"
        return e, False
    bad = nonfinite(a_parts)
    if bad:
        e.status, e.reason = "error", f"f(g.x) is not finite: {bad}"
        return e, False
    try:
        figs = measure_error(a, b, res.dtype, tol)
    except EqcheckError as exc:
        e.status, e.reason = "error", str(exc)
        return e, False
    for k in ("abs_max", "abs_mean", "rel_max", "rel_mean", "rel_norm", "eps_units", "ratio", "worst_index",
              "fields", "worst_field"):
        setattr(e, k, figs[k])
    e.status = "passed" if figs["passed"] else "failed"
    return e, all_zero(a, b)


def _conclude(res: CheckResult, zeros: list[bool]) -> CheckResult:
    statuses = {e.status for e in res.elements}
    if "error" in statuses:
        errs = [e for e in res.elements if e.status == "error"]
        res.status = "error"
        res.reason = (f"{len(errs)} of {len(res.elements)} elements could not be compared; first: "
                      f"{errs[0].label}: {errs[0].reason}")
    elif "failed" in statuses:
        res.status = "failed"
    elif zeros and all(zeros):
        return _untested(res, (
            "f(x) and f(g.x) are exactly zero at every element: every linear action maps 0 to 0, so the "
            "comparison measured nothing; check on inputs that give a non-zero output"))
    else:
        res.status = "passed"
    return res


def run_check(fn: Any, inputs: Any, in_action: Any, out_action: Any, elements: Any,
              settings: CheckSettings) -> CheckResult:
    """One check, as :func:`eqcheck.check_equivariance` describes (no precision, no recording)."""
    plan = prepare(fn, inputs, in_action, out_action, elements, settings)
    res = plan.result
    with module_mode(plan.run, settings.mode):
        reseed, why = _gate(plan, settings)
        if why:
            return _untested(res, why)
        call = caller(plan.run)

        def forward(inp: Any) -> Any:
            with torch.no_grad(), seeded(reseed):
                return call(inp)

        try:
            y = forward(plan.x)
            y_parts = named_parts(y)
        except Exception as e:  # noqa: BLE001 - any failure of fn is a result, not a crash
            res.status, res.reason = "error", f"f(x) raised {exception_text(e)}"
            return res
        empty = [p or "the output" for p, t in y_parts if t.numel() == 0]
        if empty or not y_parts:
            return _untested(res, (
                f"f(x) has no entries ({', '.join(empty) or 'no tensor'}: shape "
                f"{[tuple(t.shape) for _, t in y_parts]}): nothing to compare, so nothing is proven; "
                "check on inputs that give a non-empty output"))
        bad = nonfinite(y_parts)
        if bad:
            res.status, res.reason = "error", f"f(x) is not finite: {bad}"
            return res
        if plan.refit is not None:  # a bare declaration: act on the output's trailing axes / fields
            like = y if isinstance(plan.refit, Mapping) else y_parts[0][1]
            plan.out_action = as_action(plan.refit, "out_action", like=like)
            res.out_action = name_of(plan.out_action)
        try:
            plan.out_action.validate(y)
        except EqcheckError as e:
            res.status = "error"
            res.reason = f"f(x) does not fit out_action {name_of(plan.out_action)}: {e}"
            return res
        zeros = []
        for g in plan.elements:
            e, zero = _element(plan, settings, forward, y, g)
            res.elements.append(e)
            res.group_elements.append(g)
            zeros.append(zero)
    return _conclude(res, zeros)
