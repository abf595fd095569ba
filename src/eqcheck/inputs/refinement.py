r"""Refinement verdicts for approximate group elements: does the error fall with refinement?

At a group element that the pixel grid cannot represent (45 degrees on a square grid) even a
correct steerable model errs: its convolutions, poolings and the grid itself are discretisations
of a continuous, exactly equivariant map. That error is a discretisation error, so it **falls** as
the input gets smoother relative to the grid (lower bandwidth in cycles per pixel, or a finer
grid at the same continuous input),

.. math::  e(h) \approx c\, h^{p}, \quad p > 0, \qquad h = \text{cycles per pixel},

while a broken model (a wrong fibre permutation, a wrong frequency, an unconstrained layer)
converges to a non-zero **floor**, ``e(h) -> e_0 > 0``: the slope ``d log e / d log h`` goes to 0.

:func:`refinement_verdict` fits ``log e`` against ``log h`` over a ladder (least squares) and
reads the slope over the whole ladder and over its finest step:

* ``passed``: both slopes at least ``min_slope`` (default :data:`MIN_SLOPE`), i.e. the error keeps falling;
* ``failed``: the finest step's slope is below ``min_slope`` (the error plateaus); the floor
  reported is the error at the finest level;
* a single level cannot show a trend: :func:`single_level_verdict` is the labelled **fallback**,
  the loose bound for gross breakage (``bound``, default 0.5), for models that accept one size.

:func:`refine` runs a measurement ``level -> error`` over a ladder and returns the verdict.
:func:`check_refined` is the whole check on rendered inputs (:func:`eqcheck.inputs.check_rendered`
at every level of the ladder): a :class:`~eqcheck.results.checks.CheckResult` whose on-grid elements are
judged at rounding at every level and whose off-grid elements carry their refinement verdicts.

>>> v = refinement_verdict([0.2, 0.1, 0.05], [0.1, 0.05, 0.024])
>>> v.status, round(v.slope, 2)
('passed', 1.03)
>>> refinement_verdict([0.2, 0.1, 0.05], [1.41, 1.41, 1.35]).status
'failed'
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

from eqcheck.check.plan import conclude, entry_settings, record
from eqcheck.check.settings import CheckSettings
from eqcheck.check.tolerance import Tolerance, tolerance_for
from eqcheck.errors import InvalidArgument
from eqcheck.inputs.bandlimited import BandLimitedField
from eqcheck.inputs.scene import check_rendered
from eqcheck.results.checks import CheckResult, ElementRecord

__all__ = ["Refinement", "refinement_verdict", "single_level_verdict", "refine", "check_refined", "MIN_SLOPE",
           "FALLBACK_BOUND"]

#: The smallest log-log slope that counts as "the error falls with refinement". Measured (float64,
#: untrained 2-block C8 encoder, angular moment m=1, one continuous band-limited field rendered at
#: 32, 64, 128 px = 0.2, 0.1, 0.05 cycles/px, two seeds): max pooling 1.24-1.28 (0.11 -> 0.02),
#: average 2.4-2.6, anti-aliased 2.2-2.3 (-> 1e-3); the pair-swap, reversed-fibre and x5 mutants
#: -0.01 to +0.02 (floors 1.4-2.0). Refine the grid, not only the bandwidth: on a fixed 64 px grid
#: the correct max-pool encoder went 0.075, 0.034, 0.032 (a grid floor) for 0.2, 0.1, 0.05.
MIN_SLOPE = 0.5
#: The fallback bound at a single level (the loose 45-degree bound of eqcheck.check.tolerance).
FALLBACK_BOUND = 0.5


@dataclasses.dataclass
class Refinement:
    """A refinement verdict: ``status`` (``passed``/``failed``), the ladder (``levels``: cycles per
    pixel, coarse to fine, and ``errors``), the fitted ``slope`` (whole ladder), ``finest_slope``
    (last step), ``floor`` (the finest error when the error plateaus, else None), ``fallback``
    (True for a single-level bound) and the ``reason`` in words."""

    status: str
    levels: list[float]
    errors: list[float]
    slope: float | None
    finest_slope: float | None
    floor: float | None
    fallback: bool
    reason: str

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _slope(h: Sequence[float], e: Sequence[float]) -> float:
    lx = [math.log(v) for v in h]
    ly = [math.log(max(v, 1e-300)) for v in e]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    sxx = sum((a - mx) ** 2 for a in lx)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sxx


def refinement_verdict(levels: Sequence[float], errors: Sequence[float], *, min_slope: float = MIN_SLOPE) -> Refinement:
    """The verdict of a ladder: ``levels`` (the refinement parameter ``h``, e.g. cycles per pixel;
    any order) and the measured ``errors`` at them (module docstring)."""
    if len(levels) != len(errors):
        raise InvalidArgument(f"levels and errors differ in length: {len(levels)} vs {len(errors)}")
    pairs = sorted(zip((float(h) for h in levels), (float(e) for e in errors)), reverse=True)  # coarse -> fine
    if any(not (h > 0 and math.isfinite(h)) for h, _ in pairs) or any(not (e >= 0 and math.isfinite(e)) for _, e in pairs):
        raise InvalidArgument(f"levels must be positive and errors finite and >= 0, got {pairs}")
    if len({h for h, _ in pairs}) < 2:
        raise InvalidArgument(
            "a refinement verdict needs at least two distinct levels; with one size use single_level_verdict "
            "(the labelled loose-bound fallback)"
        )
    h, e = [p[0] for p in pairs], [p[1] for p in pairs]
    slope = _slope(h, e)
    finest = _slope(h[-2:], e[-2:])
    ladder = ", ".join(f"{a:.3g}: {b:.3g}" for a, b in pairs)
    if slope >= min_slope and finest >= min_slope:
        return Refinement("passed", h, e, slope, finest, None, False,
                          f"error falls with refinement, slope {slope:.2f} (finest step {finest:.2f}) >= {min_slope:g}, "
                          f"consistent with discretisation [cycles/px: error {ladder}]")
    return Refinement("failed", h, e, slope, finest, e[-1], False,
                      f"error plateaus: slope {slope:.2f}, finest step {finest:.2f} < {min_slope:g}; floor {e[-1]:.3g} "
                      f"at the finest level [cycles/px: error {ladder}]")


def single_level_verdict(error: float, *, bound: float = FALLBACK_BOUND, level: float | None = None) -> Refinement:
    """FALLBACK for a model that accepts one size only: the loose bound for gross breakage.

    It cannot tell a discretisation error from a small structural one; the reason says so.
    """
    error = float(error)
    status = "passed" if error <= bound else "failed"
    levels = [] if level is None else [float(level)]
    return Refinement(status, levels, [error], None, None, None, True,
                      f"FALLBACK (one level, no trend): error {error:.3g} vs the loose bound {bound:g} for gross "
                      f"breakage only; run a ladder of sizes or bandwidths for a refinement verdict")


def refine(measure: Callable[[Any], float], ladder: Sequence[Any], level_of: Callable[[Any], float] | None = None,
           *, min_slope: float = MIN_SLOPE) -> Refinement:
    """Measure ``measure(step)`` for each ``step`` of ``ladder`` and return :func:`refinement_verdict`.

    ``level_of(step)`` gives the refinement parameter of a step (default: the step itself, a number
    such as cycles per pixel). A one-step ladder gives the labelled fallback.
    """
    steps = list(ladder)
    if not steps:
        raise InvalidArgument("the ladder is empty: give at least two refinement levels")
    level_of = level_of or (lambda s: float(s))
    errors = [float(measure(s)) for s in steps]
    if len(steps) == 1:
        return single_level_verdict(errors[0], level=level_of(steps[0]))
    return refinement_verdict([level_of(s) for s in steps], errors, min_slope=min_slope)


def check_refined(
    fn: Callable[[Any], Any],
    scene: Any,
    out_action: Any,
    elements: Sequence[Any],
    ladder: Sequence[Any],
    *,
    level_of: Callable[[Any], float] | None = None,
    group: Any = None,
    summary: Any = None,
    min_slope: float = MIN_SLOPE,
    settings: CheckSettings | None = None,
    **options: Any,
) -> CheckResult:
    """The equivariance check on rendered inputs over a refinement ladder, every element judged.

    ``scene`` is a :class:`~eqcheck.inputs.BandLimitedField` (``ladder``: image sizes; the level of
    a size is the field's bandwidth in cycles per pixel there) or any ``scene(step) -> render``
    with ``render(g) -> input`` (then ``level_of(step)`` gives the refinement parameter ``h``,
    coarse = large). At every step :func:`eqcheck.inputs.check_rendered` measures ``f(render(g))``
    against ``out(g, f(render(e)))`` with nothing interpolated. The verdict per element:

    * on the grid (multiples of 90 degrees): the rounding tolerance, at **every** level (the
      element's figures are the worst level's);
    * off the grid: :func:`refinement_verdict` of its ``rel_norm`` errors over the ladder: passed
      when they fall at slope ``>= min_slope``, failed when they plateau. The element's figures
      are the finest level's, its tolerance the largest error that finest step could have and
      still pass (``e_prev * (h_fine / h_prev) ** min_slope``), its ``reason`` the verdict. An
      element already at rounding at the finest level (``rel_max`` within the dtype's rounding
      tolerance) passes: a flat ladder there is no floor, there is nothing left to fall.

    ``settings`` (a :class:`~eqcheck.check.settings.CheckSettings`) and keyword options beside it
    (``dtype``, default the plugin's ``--eqcheck-dtype`` if set, else the rendered input's;
    ``mode``; ``expected``; ``record``; the labels ``name``, ``model``, ``stage``) are those of
    :func:`~eqcheck.inputs.check_rendered`, which runs every level with them.

    ``result.reason`` gives the ladder and every off-grid element's slope and floor. A model that
    accepts one size only: use :func:`eqcheck.inputs.check_rendered` with a bound (the fallback).
    """
    s = entry_settings(settings, options)
    steps, scene, levels = _ladder(scene, ladder, level_of)
    inner = s.replace(record=False)
    runs = [check_rendered(fn, scene(st), out_action, elements, group=group, summary=summary, measure_off_grid=True,
                           settings=inner) for st in steps]
    order = sorted(range(len(steps)), key=lambda i: -levels[i])  # coarse -> fine
    finest = runs[order[-1]]
    res = CheckResult(
        name=s.labels.name or finest.name.replace("rendered input", "rendered input, refinement ladder"),
        group=finest.group, in_action=f"rendered at the rotated pose (sampled, exact), ladder {steps}",
        out_action=finest.out_action, dtype=finest.dtype, status="passed", model=s.labels.model,
        stage=s.labels.stage, mode=s.mode, expected=s.expected,
    )
    notes = []
    hs = [levels[i] for i in order]
    for j, e_fine in enumerate(finest.elements):
        per_level = [runs[i].elements[j] for i in order]
        e, note = _judged(per_level, hs, min_slope, finest.dtype)
        moved = [x.moved for x in per_level if x.moved is not None]
        e.moved = max(moved) if moved else None  # evidence when g moved the input at some level
        e.degenerate = bool(moved) and all(x.degenerate for x in per_level)
        if note:
            notes.append(note)
        res.elements.append(e)
        res.group_elements.append(finest.group_elements[j])
    conclude(res)
    ladder_txt = ", ".join(f"{st} ({h:.3g})" for st, h in zip(steps, levels))
    res.reason = f"refinement ladder {ladder_txt}" + (f"; off the grid {'; '.join(notes)}" if notes else "")
    return record(res, s)


def _ladder(scene: Any, ladder: Sequence[Any], level_of: Callable[[Any], float] | None
            ) -> tuple[list[Any], Callable[[Any], Any], list[float]]:
    """The steps, ``step -> render`` and the levels of a ladder (validated)."""
    steps = list(ladder)
    if isinstance(scene, BandLimitedField):
        field = scene
        if level_of is None:
            level_of = field.cycles_per_pixel
        scene = lambda size: (lambda g: field.render(g, int(size)))  # noqa: E731
    elif not callable(scene):
        raise InvalidArgument(f"scene must be a BandLimitedField or a callable step -> render(g), got {type(scene).__name__}")
    if len(steps) < 2:
        raise InvalidArgument(f"a refinement ladder needs at least two steps, got {steps!r}; with one size use "
                              f"eqcheck.inputs.check_rendered with a bound (the labelled fallback)")
    level_of = level_of or (lambda st: float(st))
    levels = [float(level_of(st)) for st in steps]
    if len(set(levels)) != len(levels):
        raise InvalidArgument(f"the ladder's levels must differ, got {dict(zip(steps, levels))}")
    return steps, scene, levels


def _judged(per_level: list[ElementRecord], hs: list[float], min_slope: float, dname: str
            ) -> tuple[ElementRecord, str]:
    """One element judged over the ladder (``per_level``: coarse to fine) and its note for the
    result's reason ("" for on-grid and broken elements)."""
    e_fine = per_level[-1]
    broken = next((x for x in per_level if x.status == "error" or x.rel_norm is None
                   or not math.isfinite(x.rel_norm)), None)
    if broken is not None:  # the module raised or gave NaN at some level: no ladder to judge
        e = dataclasses.replace(broken)
        e.status = "error"
        e.reason = f"at one level of the ladder: {broken.reason or 'no error figure could be measured'}"
        return e, ""
    if e_fine.exact:
        worst = max(per_level, key=lambda x: x.ratio if x.ratio is not None else float("inf"))
        e = dataclasses.replace(worst)
        e.status = "failed" if any(x.status != "passed" for x in per_level) else "passed"
        return e, ""
    errs = [x.rel_norm for x in per_level]
    v = refinement_verdict(hs, errs, min_slope=min_slope)
    bound = errs[-2] * (hs[-1] / hs[-2]) ** min_slope
    rounding = tolerance_for(dname, True).rtol
    if e_fine.rel_max <= rounding:  # nothing left to fall: a slope there means nothing, a flat ladder no floor
        v = dataclasses.replace(v, status="passed", floor=None, reason=(
            f"at rounding at the finest level (rel_max {e_fine.rel_max:.3g} <= {rounding:g}, the "
            f"{dname} rounding tolerance): no discretisation error left to fall "
            f"[cycles/px: error {', '.join(f'{a:.3g}: {b:.3g}' for a, b in zip(hs, errs))}]"))
        bound = max(bound, rounding)
    e = dataclasses.replace(e_fine, status=v.status, ratio=errs[-1] / bound if bound > 0 else float("inf"))
    e.tolerance = Tolerance(atol=0.0, rtol=bound, metric="norm", why=(
        f"{dname}, off-grid element: refinement verdict over {len(hs)} levels "
        f"(slope >= {min_slope:g}); the finest step may err at most rtol={bound:.3g}"))
    e.reason = v.reason
    return e, f"{e.label}: slope {v.slope:.2f}" + (f", floor {v.floor:.3g}" if v.floor is not None else "")
