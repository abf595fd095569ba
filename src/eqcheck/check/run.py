"""The check loop: measure ``f(rho_in(g) x)`` against ``rho_out(g) f(x)`` at each element ``g``.

:func:`run_check` is :func:`eqcheck.check_equivariance` without the extras (the float32/float64
verdict and recording, added by :mod:`eqcheck.check.api`). It never raises because of ``f``: a module
that raises, returns NaN/Inf, changes shape or structure gives status ``"error"`` with the reason,
and the other elements are still measured. It never passes on nothing either:

* empty inputs are refused (:class:`~eqcheck.errors.InvalidArgument`);
* an output with no entries, train-mode dropout (unless reseeded), batch statistics on a batch
  that is not a group orbit, and outputs that are exactly zero on both sides at every element
  give ``"untested"``, with the reason;
* an element that leaves the input unchanged (``||g.x - x|| / ||x||`` within the dtype's rounding
  tolerance: the identity, an invariant input) is **degenerate**: it counts toward ``passed``
  only by failing; a check with no other element is ``"untested"``;
* with default elements, when the two actions' groups differ (SO(3) in, O(3) out) the check runs
  on the larger group if both actions can act with its elements, and is ``"untested"`` with the
  reason otherwise: it never narrows silently. ``result.coverage`` records the group checked and
  which of its generators the informative elements cover;
* the model runs on a copy of each input: one that writes into its input is ``"error"``, "the
  model changed its input in place", and the caller's tensor is untouched.
"""

from __future__ import annotations

from typing import Any

import torch

from eqcheck.check.declarations import as_action, exactness, is_composite
from eqcheck.check.elements import choose_elements, coverage, describe_elements
from eqcheck.check.measure import all_zero, measure_error, movement, round_trip
from eqcheck.check.plan import InputChanged, Plan, conclude, guarded, prepare
from eqcheck.check.settings import CheckSettings
from eqcheck.check.tolerance import degenerate_bound, tolerance_for
from eqcheck.errors import EqcheckError
from eqcheck.results.checks import CheckResult, ElementRecord
from eqcheck.results.figures import verdict
from eqcheck.util.runtime import (
    batch_statistics_layers,
    caller,
    exception_text,
    fn_name,
    module_mode,
    name_of,
    seeded,
    stochastic_layers,
)
from eqcheck.util.trees import named_parts, nonfinite

__all__ = ["run_check", "new_result"]


def new_result(fn: Any, plan: Plan) -> CheckResult:
    """The result a check fills, labelled from ``plan.settings`` (status ``passed`` until
    :func:`~eqcheck.check.plan.conclude` says otherwise)."""
    s = plan.settings
    in_name, out_name = name_of(plan.in_action), name_of(plan.out_action)
    return CheckResult(
        name=s.labels.name or f"{fn_name(fn)}: {in_name} -> {out_name}",
        group=plan.in_action.group.name, in_action=in_name, out_action=out_name,
        dtype=plan.dname, status="passed", model=s.labels.model, stage=s.labels.stage,
        mode=s.mode, seed=plan.seed, expected=s.expected,
    )


def _untested(res: CheckResult, reason: str) -> CheckResult:
    res.status, res.reason = "untested", reason
    return res


def _gate(plan: Plan, res: CheckResult) -> tuple[int | None, str]:
    """The reseeding needed (dropout, ``stochastic="seeded"``), or an untested reason; replaces
    ``plan.x`` by its group orbit for batch statistics."""
    group, settings = plan.in_action.group, plan.settings
    dropout = stochastic_layers(plan.run)
    reseed = None
    if dropout:
        if settings.stochastic == "untested":
            return None, (
                f"stochastic: {', '.join(dropout)} drop(s) at random in train mode, so f(g.x) and "
                "g.f(x) use different masks; check in mode='eval', or pass stochastic='seeded' to "
                "reseed torch identically before every call"
            )
        reseed = res.seed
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
        res.reason = (f"batch statistics in {', '.join(batch_stats)}: checked on an orbit batch of "
                              f"{plan.x.shape[0]} (the inputs under all of {group.name})")
    return reseed, ""


def _element(plan: Plan, res: CheckResult, forward: Any, y: Any, g: Any) -> tuple[ElementRecord, bool]:
    """Measure and judge one element; returns its :class:`ElementRecord` and whether every field
    was exactly zero on both sides."""
    in_action, out_action = plan.in_action, plan.out_action
    exact, how = exactness(in_action, out_action, g)
    over = plan.settings.tolerance_overrides(exact)

    def failed(reason: str, tol: Any) -> tuple[ElementRecord, bool]:
        return ElementRecord(label=g.label, radians=g.radians, exact=exact, status="error", tolerance=tol,
                             reason=reason), False

    try:
        xg = in_action(g, plan.x)
        b = out_action(g, y)
        floor = None if exact else round_trip(in_action, g, plan.x, xg) + round_trip(out_action, g, y, b)
    except Exception as exc:  # noqa: BLE001
        tol = tolerance_for(res.dtype, exact, how=how, built_in=plan.built_in, **over)
        return failed(f"applying the action raised {exception_text(exc)}", tol)
    tol = tolerance_for(res.dtype, exact, how=how, interpolation_floor=floor, built_in=plan.built_in, **over)
    try:
        a = out_action.mask(forward(xg))
        a_parts = named_parts(a)
    except InputChanged as exc:
        return failed(str(exc), tol)
    except Exception as exc:  # noqa: BLE001
        return failed(f"f(g.x) raised {exception_text(exc)}", tol)
    bad = nonfinite(a_parts)
    if bad:
        return failed(f"f(g.x) is not finite: {bad}", tol)
    try:
        figs = measure_error(a, b, res.dtype, tol)
    except EqcheckError as exc:
        return failed(str(exc), tol)
    e = ElementRecord.measured(g.label, g.radians, exact, figs, verdict(figs.ratio), tol)
    e.moved = movement(plan.x, xg)
    e.degenerate = e.moved <= degenerate_bound(res.dtype)
    return e, all_zero(a, b)


def _checked_group(plan: Plan, elements: Any) -> tuple[Any, str]:
    """The group the check runs on and, when there is none it may run on, the reason. Given
    elements are the caller's choice (the input's group); default ones come from the larger of the
    two actions' groups when both actions act with its elements, and otherwise from neither."""
    gi = plan.in_action.group
    go = getattr(plan.out_action, "group", gi)
    if elements is not None or go is None or gi == go:
        return gi, ""
    larger = go if gi.embeds_into(go) else gi if go.embeds_into(gi) else None
    if larger is None:
        return gi, ""
    if larger.embeds_into(gi) and larger.embeds_into(go):
        return larger, ""
    smaller, side = (gi, "in_action") if larger is go else (go, "out_action")
    return None, (
        f"in_action acts on {gi.name} but out_action on {go.name}: {side} cannot act with every element of "
        f"{larger.name}, and checking only {smaller.name} would claim less than the declarations say "
        f"(never narrowed silently); declare both actions on {larger.name}, or pass elements= of "
        f"{smaller.name} to check {smaller.name} on purpose"
    )


def _coverage(res: CheckResult, group: Any, elements: Any, chosen: list[Any], n_samples: int) -> None:
    informative = [g for g, e in zip(res.group_elements, res.elements) if e.informative]
    gens, generated = coverage(group, informative)
    res.coverage = {"group": group.name, "order": group.order if group.is_finite else None,
                    "elements": describe_elements(group, elements, n_samples, chosen),
                    "generators": gens, "generated": generated}


def run_check(fn: Any, inputs: Any, in_action: Any, out_action: Any, elements: Any,
              settings: CheckSettings) -> CheckResult:
    """One check, as :func:`eqcheck.check_equivariance` describes (no precision, no recording)."""
    plan = prepare(fn, inputs, settings, in_action=in_action, out_action=out_action)
    res = new_result(fn, plan)
    group, refused = _checked_group(plan, elements)
    if refused:
        return _untested(res, refused)
    els = choose_elements(group, elements, settings.n_samples, plan.seed)
    res.group = group.name
    with module_mode(plan.run, settings.mode):
        reseed, why = _gate(plan, res)
        if why:
            return _untested(res, why)
        call = guarded(caller(plan.run))

        def forward(inp: Any) -> Any:
            with torch.no_grad(), seeded(reseed):
                return call(inp)

        try:
            y = forward(plan.x)
            y_parts = named_parts(y)
        except InputChanged as e:
            res.status, res.reason = "error", str(e)
            return res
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
            like = y if is_composite(plan.refit) else y_parts[0][1]
            plan.out_action = as_action(plan.refit, "out_action", like=like)
            res.out_action = name_of(plan.out_action)
        try:
            plan.out_action.validate(y)
        except EqcheckError as e:
            res.status = "error"
            res.reason = f"f(x) does not fit out_action {name_of(plan.out_action)}: {e}"
            return res
        zeros = []
        for g in els:
            e, zero = _element(plan, res, forward, y, g)
            res.elements.append(e)
            res.group_elements.append(g)
            zeros.append(zero)
    _coverage(res, group, elements, els, settings.n_samples)
    return conclude(res, zeros)
