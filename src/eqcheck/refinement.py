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

from eqcheck.errors import InvalidArgument

__all__ = ["Refinement", "refinement_verdict", "single_level_verdict", "refine", "MIN_SLOPE", "FALLBACK_BOUND"]

#: The smallest log-log slope that counts as "the error falls with refinement". Measured (float64,
#: untrained 2-block C8 encoder, angular moment m=1, one continuous band-limited field rendered at
#: 32, 64, 128 px = 0.2, 0.1, 0.05 cycles/px, two seeds): max pooling 1.24-1.28 (0.11 -> 0.02),
#: average 2.4-2.6, anti-aliased 2.2-2.3 (-> 1e-3); the pair-swap, reversed-fibre and x5 mutants
#: -0.01 to +0.02 (floors 1.4-2.0). Refine the grid, not only the bandwidth: on a fixed 64 px grid
#: the correct max-pool encoder went 0.075, 0.034, 0.032 (a grid floor) for 0.2, 0.1, 0.05.
MIN_SLOPE = 0.5
#: The fallback bound at a single level (the loose 45-degree bound of eqcheck.tolerance).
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
