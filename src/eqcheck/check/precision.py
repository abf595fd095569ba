"""Numerical or structural? The same check in float32 and float64.

A correct network's error at an exact element is rounding: it scales with the machine epsilon, so
it shrinks by about ``eps32 / eps64 = 2**29 ~ 5e8`` in float64. A broken layer's error does not
shrink at all. With ``e32`` and ``e64`` the worst ``rel_max`` of the compared elements and
``ratio = e32 / e64``, :func:`classify` says

* ``"rounding"`` when ``ratio >= 1e4`` (:data:`ROUNDING_RATIO`) or ``e64 <= 1e-12``
  (:data:`FLOAT64_FLOOR`: float64 rounding level; this also covers zero error); also when the
  float64 run was a copy of a module built in float32 and ``e64 <= 100 eps32 ~ 1.2e-5``
  (:data:`STORED_FLOAT32_FLOOR`): the rounding is then stored in its parameters and cached bases
  and no float64 arithmetic removes it (escnn samples its kernel bases in float32: a C8 stack shows
  ~1e-6 in float32 and still ~2e-7 in float64); ``reason`` says so;
* ``"structural"`` when ``ratio <= 10`` (:data:`STRUCTURAL_RATIO`) and ``e64 > 1e-12``;
* ``"inconclusive"`` in between (e.g. a basis computed numerically to 1e-7, which float64 cannot
  improve).

Exact elements are compared when the check has any (interpolated rotations carry their own error,
which does not shrink in float64 either: "structural" there means "not rounding", and ``basis``
says so).
"""

from __future__ import annotations

from typing import Any

import torch

from eqcheck.check.run import run_check
from eqcheck.results.checks import CheckResult, Precision
from eqcheck.util.runtime import tensors_of
from eqcheck.check.settings import CheckSettings

__all__ = [
    "ROUNDING_RATIO",
    "STRUCTURAL_RATIO",
    "FLOAT64_FLOOR",
    "STORED_FLOAT32_FLOOR",
    "classify",
    "compare_precision",
]

ROUNDING_RATIO = 1e4
STRUCTURAL_RATIO = 10.0
FLOAT64_FLOOR = 1e-12
STORED_FLOAT32_FLOOR = 100 * 2.0**-23


def classify(float32_rel: float, float64_rel: float, basis: str = "", upcast: bool = False) -> Precision:
    """The verdict for a float32 error ``float32_rel`` and a float64 error ``float64_rel``;
    ``upcast``: the float64 run used a copy of a module built in float32.

    >>> classify(3e-7, 1e-15).verdict
    'rounding'
    >>> classify(0.4, 0.4).verdict
    'structural'
    """
    e32, e64 = float(float32_rel), float(float64_rel)
    if e64 == 0:
        ratio = float("inf") if e32 > 0 else 1.0
    else:
        ratio = e32 / e64
    reason = ""
    if e64 <= FLOAT64_FLOOR or ratio >= ROUNDING_RATIO:
        verdict = "rounding"
    elif upcast and e64 <= STORED_FLOAT32_FLOOR:
        verdict = "rounding"
        reason = (f"the float64 error {e64:.2g} stays at float32 rounding level: the module was built in "
                  "float32, so its parameters (and cached bases: escnn samples kernel bases in float32) "
                  "carry float32 rounding that float64 arithmetic cannot remove; not a broken layer")
    elif ratio <= STRUCTURAL_RATIO:
        verdict = "structural"
    else:
        verdict = "inconclusive"
    return Precision(float32_rel=e32, float64_rel=e64, ratio=ratio, verdict=verdict, basis=basis, reason=reason)


def _basis(r32: CheckResult, r64: CheckResult) -> tuple[float, float, str]:
    exact = [e.label for e in r32.elements if e.exact]
    labels = exact or [e.label for e in r32.elements]
    by64 = {e.label: e for e in r64.elements}

    def worst(res_elements: list[Any]) -> float:
        vals = [e.rel_max for e in res_elements if e.rel_max is not None]
        return max(vals) if vals else 0.0

    e32 = worst([e for e in r32.elements if e.label in labels])
    e64 = worst([by64[l] for l in labels if l in by64])
    if exact:
        basis = f"{len(exact)} exact element(s)"
    else:
        basis = (f"{len(labels)} approximate element(s): their interpolation error does not shrink in "
                 "float64 either, so 'structural' here means 'not rounding'")
    return e32, e64, basis


def compare_precision(
    fn: Any,
    inputs: Any,
    in_action: Any = None,
    out_action: Any = None,
    elements: Any = None,
    *,
    settings: CheckSettings | None = None,
    **options: Any,
) -> Precision:
    """Run the check (:func:`eqcheck.check.run.run_check`) in float32 and in float64 (the module
    deep-copied before each cast, never cast in place) and :func:`classify` the two errors.

    ``settings`` / keyword options are those of :func:`eqcheck.check_equivariance` (``mode``,
    ``seed``, ...); ``dtype``, ``precision`` and ``record`` are set here (the two inner checks are
    not recorded). When either run cannot be made (status error/untested, e.g. a plain function
    that cannot run in float64) the verdict is ``"unavailable"`` with the reason.
    """
    options = {k: v for k, v in options.items() if k not in ("dtype", "precision", "record")}
    base = CheckSettings.build(settings, **options)
    runs = {}
    for dt in ("float32", "float64"):
        r = run_check(fn, inputs, in_action, out_action, elements,
                      base.replace(dtype=dt, precision=False, record=False))
        if r.status not in ("passed", "failed"):
            return Precision(None, None, None, "unavailable",
                             reason=f"the {dt} run gave status {r.status}: {r.reason}")
        runs[dt] = r
    e32, e64, basis = _basis(runs["float32"], runs["float64"])
    upcast = isinstance(fn, torch.nn.Module) and any(
        t.dtype in (torch.float32, torch.float16, torch.bfloat16) for t in tensors_of(fn) if t.is_floating_point()
    )
    return classify(e32, e64, basis, upcast=upcast)
