r"""Checks on inputs rendered at the rotated pose: ``f(render(g))`` against ``rho_out(g) f(render(e))``.

A **scene** is any callable ``render(g) -> input`` that draws the input *as it looks after* ``g``:
a band-limited field sampled on the rotated grid (:class:`~eqcheck.inputs.BandLimitedField`), a
mesh rotated by ``Rz(-theta)`` and rasterised, a simulator. ``render(g)`` is ``g . x`` exactly for
every angle (nothing is interpolated), so the identity checked,

.. math::  S(f(\mathrm{render}(g))) = \rho_S(g)\, S(f(\mathrm{render}(e))) ,

carries no harness error on the input side. ``S`` is the comparison on the output side:

* outputs on which ``g`` acts exactly (vectors, points, meshes, fibres without space: any
  action with ``is_exact(g)``): ``S`` is the identity and the harness adds no error at all, so the
  whole residual is the model's own discretisation error;
* spatial fields at an odd multiple of 45 degrees: rotating them would interpolate. Pass a
  ``summary``: :class:`~eqcheck.inputs.AngularMoment` (``sum_p w(r) ((x - i y) / R)^m F(p)``,
  transforms by ``e^{-i m theta} rho(g)``: no interpolation), or a pooled/masked comparison of
  your own. :func:`output_round_trip` measures the share that interpolating the output instead
  would add (``||g^-1 . (g . y) - y|| / ||y||``).

Tolerances: at elements that act exactly on the pixel grid (multiples of 90 degrees) the rounding
tolerance of :mod:`eqcheck.check.tolerance`; at the others the model's own discretisation error remains
and the bound is the caller's ``rtol`` (required; pick it from a refinement ladder,
:mod:`eqcheck.inputs.refinement`, or the measured figures of a correct model), never a silent default.

The run goes through the one pipeline (:mod:`eqcheck.check.plan`): the dtype of the settings, the
session (``--eqcheck-dtype``) or the rendered input, a module deep-copied before any cast, each
rendered input cast like the first, one rule for the status.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import torch

from eqcheck.actions.image import quarter_turns
from eqcheck.check.measure import all_zero, measure_error, movement
from eqcheck.check.plan import InputChanged, Plan, conclude, entry_settings, guarded, prepare, record
from eqcheck.check.settings import CheckSettings
from eqcheck.check.tolerance import Tolerance, degenerate_bound, tolerance_for
from eqcheck.errors import InvalidArgument
from eqcheck.groups import Element, Group
from eqcheck.inputs.summaries import angular_moment, expected_moment
from eqcheck.results.checks import CheckResult, ElementRecord
from eqcheck.results.figures import verdict
from eqcheck.util.runtime import caller, exception_text, module_mode
from eqcheck.util.trees import named_parts, nonfinite

__all__ = ["AngularMoment", "check_rendered", "output_round_trip"]


class AngularMoment:
    """The output summary ``M_m`` of :mod:`eqcheck.inputs.summaries` for a field with fibre action ``fibre``.

    ``fibre``: a :class:`~eqcheck.actions.FieldTypeAction` (its :meth:`fibre_matrix` gives
    ``rho(g)``). Calling it on ``(B, C, n, n)`` gives the moments as a real ``(B, C, 2)`` tensor;
    :meth:`act` applies ``e^{-i m theta} rho(g)`` to such a tensor. ``frequency`` (cycles per pixel):
    the band-pass moment of :mod:`eqcheck.inputs.summaries`.
    """

    def __init__(self, fibre: Any, order: int = 1, frequency: float | None = None) -> None:
        if not hasattr(fibre, "fibre_matrix"):
            raise InvalidArgument(
                f"AngularMoment needs the field's fibre action (a FieldTypeAction), got {type(fibre).__name__}"
            )
        self.fibre, self.order, self.frequency = fibre, int(order), frequency
        band = "" if frequency is None else f", band-pass {frequency:g} cycles/px"
        self.name = f"angular moment m={order}{band} of {fibre.name}"

    def __call__(self, y: Any) -> torch.Tensor:
        return torch.view_as_real(angular_moment(getattr(y, "tensor", y), self.order, self.frequency))

    def act(self, g: Element, m: torch.Tensor) -> torch.Tensor:
        mc = torch.view_as_complex(m.contiguous())
        return torch.view_as_real(expected_moment(mc, self.fibre.fibre_matrix(g), float(g.radians), self.order))


def _on_grid(g: Element) -> bool:
    return quarter_turns(g) is not None


def _elements(elements: Sequence[Any], group: Group | None) -> list[Element]:
    els = [group.element(index=e) if isinstance(e, int) and group is not None else e for e in elements]
    if not els or not all(isinstance(g, Element) for g in els):
        raise InvalidArgument(f"elements must be group Elements (or indices with group=), got {elements!r}")
    return els


def _off_grid_bound(rtol: float | str | None, measure_off_grid: bool, s: CheckSettings) -> tuple[float | None, str]:
    """The norm-relative bound at off-grid elements (None: measured only) and the words naming how
    "measured only" was asked for (``rtol='measure'`` is round two's spelling of ``measure_off_grid``)."""
    if isinstance(rtol, str):
        if rtol != "measure":
            raise InvalidArgument(f"rtol must be a number, None or 'measure', got {rtol!r}")
        return None, "rtol='measure'"
    if measure_off_grid:
        return None, "measure_off_grid=True"
    return (rtol if rtol is not None else s.approx_rtol), ""


def _refuse(els: list[Element], bound: float | None, measured_only: str, out_action: Any, summary: Any) -> None:
    off = [g for g in els if not _on_grid(g)]
    if off and bound is None and not measured_only:
        raise InvalidArgument(
            f"{', '.join(g.label for g in off)} are not pixel permutations: the model's own discretisation "
            f"error remains even on a rendered input, so pass rtol= (from a refinement ladder, "
            f"eqcheck.inputs.refinement, or a correct model's measured figure)"
        )
    if summary is None:
        bad = [g.label for g in els if not out_action.is_exact(g)]
        if bad:
            raise InvalidArgument(
                f"{out_action.name} interpolates at {', '.join(bad)}: compare a summary that transforms "
                f"exactly instead (summary=AngularMoment(FieldTypeAction(out_type)))"
            )


def _tolerance(g: Element, plan: Plan, bound: float | None, measured_only: str, summary: Any) -> Tolerance:
    dname, s = plan.dname, plan.settings
    if _on_grid(g):
        return tolerance_for(dname, True, how="rendered input, pixel permutation on the grid",
                             **s.tolerance_overrides(True))
    how = (f"{dname}, off-grid element: input rendered at the rotated pose (no interpolation), output "
           f"compared {'by ' + summary.name if summary else 'exactly'}; ")
    if measured_only:
        return Tolerance(atol=s.approx_atol or 0.0, rtol=1.0, metric="norm",
                         why=how + f"measured only, no bound ({measured_only})")
    return Tolerance(atol=s.approx_atol or 0.0, rtol=float(bound), metric="norm",
                     why=how + f"bound rtol={bound:g} on the model's own discretisation error (caller's figure)")


def check_rendered(
    fn: Callable[[Any], Any],
    render: Callable[[Element | None], Any],
    out_action: Any,
    elements: Sequence[Any],
    *,
    group: Group | None = None,
    summary: AngularMoment | None = None,
    rtol: float | str | None = None,
    measure_off_grid: bool = False,
    settings: CheckSettings | None = None,
    **options: Any,
) -> CheckResult:
    """``f(render(g))`` against ``out(g, f(render(e)))`` at each element (module docstring).

    **Arguments:** ``fn`` (a module or function); ``render`` (``g -> input``, ``None`` or the identity
    for the unrotated input); ``out_action`` (an eqcheck Action on the output, or, with ``summary``,
    the action is ``summary.act`` and ``out_action`` only names it); ``elements`` (Elements, or indices
    with ``group``); ``rtol`` (norm-relative bound at the off-grid elements, the approximate
    elements' ``approx_rtol``: required when there are any); ``measure_off_grid`` (record the
    off-grid figures with status ``untested`` and the reason, no bound, for models whose own error
    there says nothing, e.g. an untrained network; round two spelled it ``rtol="measure"``, which
    still works); ``settings`` (a :class:`~eqcheck.check.settings.CheckSettings`; keyword options
    beside it override its fields: ``dtype``, default the plugin's ``--eqcheck-dtype`` if set, else
    the rendered input's; ``mode``; ``atol`` / ``rtol`` of the settings for the on-grid elements,
    ``approx_atol`` / ``approx_rtol`` for the off-grid ones; ``expected``, ``record`` and the labels
    ``name``, ``model``, ``stage``).
    """
    s = entry_settings(settings, options)
    bound, measured_only = _off_grid_bound(rtol, measure_off_grid, s)
    group = group or getattr(out_action, "group", None)
    els = _elements(elements, group)
    _refuse(els, bound, measured_only, out_action, summary)
    plan = prepare(fn, render(None), s, sides=(), what="rendered")
    out_name = summary.name if summary is not None else getattr(out_action, "name", str(out_action))
    res = CheckResult(
        name=s.labels.name or f"{getattr(fn, '__name__', type(fn).__name__)}: rendered input -> {out_name}",
        group=getattr(group, "name", "?"), in_action="rendered at the rotated pose (sampled, exact)",
        out_action=out_name, dtype=plan.dname, status="passed", model=s.labels.model, stage=s.labels.stage,
        mode=s.mode, expected=s.expected,
    )
    act = summary.act if summary is not None else out_action
    view = summary if summary is not None else (lambda y: y)
    call = guarded(caller(plan.run))

    def outcome(x: Any) -> tuple[Any, str]:
        """``(view(f(x)), "")``, or ``(None, why)`` when ``f`` raises, returns NaN / Inf or writes
        into its input (it runs on a copy)."""
        try:
            y = call(x)
        except InputChanged as exc:
            return None, str(exc)
        except Exception as exc:  # noqa: BLE001 - the module's failure is the check's result
            return None, f"the module raised {exception_text(exc)}"
        bad = nonfinite(named_parts(y))
        return (None, f"the output is not finite: {bad}") if bad else (view(y), "")

    zeros = []
    with module_mode(plan.run, s.mode), torch.no_grad():
        y0, why0 = outcome(plan.x)
        for g in els:
            tol = _tolerance(g, plan, bound, measured_only, summary)
            xg = plan.cast(render(g))
            a, why = (None, why0) if why0 else outcome(xg)
            b = None if why else act(g, y0)
            e = _element(g, a, b, why, tol, plan.dname, measured_only)
            if not why:  # how far g moved the input: a rendered input unchanged by g is no evidence
                e.moved = movement(plan.x, xg)
                e.degenerate = e.moved <= degenerate_bound(plan.dname)
                zeros.append(all_zero(a, b))
            res.elements.append(e)
            res.group_elements.append(g)
    conclude(res, zeros)
    off = [g for g in els if not _on_grid(g)]
    if measured_only and off:
        res.reason = f"{len(off)} off-grid element(s) measured only, not judged ({measured_only})"
    return record(res, s)


def _element(g: Element, a: Any, b: Any, why: str, tol: Tolerance, dname: str,
             measured_only: str) -> ElementRecord:
    """One element's record (``why``: the module failed there)."""
    exact = _on_grid(g)
    if why:  # status "error", the run goes on (as check_equivariance)
        return ElementRecord(label=g.label, radians=g.radians, exact=exact, status="error", tolerance=tol,
                             reason=why)
    figs = measure_error(a, b, dname, tol)
    status = "untested" if (measured_only and not exact) else verdict(figs.ratio)
    e = ElementRecord.measured(g.label, g.radians, exact, figs, status, tol)
    if status == "untested":
        e.reason = f"off the grid, measured only ({measured_only}): the figures are recorded, not judged"
    return e


def output_round_trip(action: Any, g: Element, y: torch.Tensor) -> float:
    """``||g^-1 . (g . y) - y|| / ||M y||``: what interpolating the output by ``action`` costs at ``g``."""
    back = action(g.inverse(), action(g, y))
    ref = action.mask(y)
    return float(torch.linalg.vector_norm(back - ref) / torch.linalg.vector_norm(ref))
