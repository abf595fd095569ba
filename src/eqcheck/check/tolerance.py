"""The tolerance policy: how far ``f(g.x)`` may be from ``g.f(x)`` before a check fails.

A check compares, for each group element ``g``, the output on the transformed input
``a = f(rho_in(g) x)`` with the transformed output ``b = rho_out(g) f(x)``. An element passes when

.. math::

    \\max_i |a_i - b_i| \\le \\mathrm{atol} + \\mathrm{rtol} \\cdot \\max_i |b_i|

(``metric="max"``: the worst single output entry against the output's scale) or, for approximate
elements,

.. math::

    \\|a - b\\|_2 \\le \\mathrm{atol} \\sqrt{n} + \\mathrm{rtol} \\cdot \\|b\\|_2

(``metric="norm"``: the norm-relative error, which does not blow up on the few border pixels that an
interpolated rotation cannot reproduce).

**Unit-free.** The defaults have no absolute floor (``atol = 0``): the bound is a multiple of the
output's own scale (``max|b|`` or ``||b||``, per field of a structured output), so an output
scaled by ``c`` (millimetres instead of metres) gets a bound scaled by ``c`` and the same
verdict. An absolute floor would hide a real defect on small outputs (a bias 1000x smaller than
the outputs passed under ``atol = 1e-6`` once the outputs were below ~1e-3) and flag rounding on
large ones. **Zero rule:** where ``b`` is exactly zero the bound is zero: only an exact zero
agrees, anything else is an infinite relative error; a check whose outputs are exactly zero on
both sides at every element measured nothing and is ``untested``. Outputs that should be zero but
carry rounding noise are judged relative to that noise: pass ``atol`` (in output units) when you
mean an absolute floor, and the ``why`` says it is yours.

The tolerance depends on two things, and the :attr:`Tolerance.why` text says both:

* the dtype (rounding of a correct network grows with its depth; the defaults allow roughly
  ``1000 eps`` relative for float32 and ``5e5 eps`` for float64, see :data:`EXACT`);
* whether the group element acts **exactly** on both the input and the output (a pixel permutation
  such as a 90-degree rotation, a channel permutation, a matrix product) or only
  **approximately** (a 45-degree rotation of an image interpolates). Exact elements leave only
  rounding error, so they get a tight, dtype-scaled tolerance; approximate elements get a loose one
  (:data:`APPROXIMATE`) that flags gross breakage only. They are reported separately, never
  averaged together.
"""

from __future__ import annotations

from typing import Any

from eqcheck.errors import check_finite_float
from eqcheck.results.tolerance import Tolerance, dtype_name, machine_epsilon

__all__ = [
    "Tolerance",
    "EXACT",
    "APPROXIMATE",
    "INTERPOLATION_FACTOR",
    "degenerate_bound",
    "machine_epsilon",
    "tolerance_for",
    "dtype_name",
]

#: Defaults for exact elements: (atol, rtol) per dtype. rtol is about 1e3 eps (float32), 5e5 eps
#: (float64: float64 checks often involve bases computed numerically, e.g. emlp's, to ~1e-12).
#: atol is 0: the bound scales with the output (unit-free, see the module docstring).
EXACT: dict[str, tuple[float, float]] = {
    "float16": (0.0, 2e-2),
    "bfloat16": (0.0, 1e-1),
    "float32": (0.0, 1e-4),
    "float64": (0.0, 1e-10),
}

#: Defaults for approximate elements (interpolated rotations): (atol, rtol), metric "norm".
#: A correct C8 network shows 10-40 % norm-relative error at 45 degrees on 17x17 to 33x33 grids
#: (smooth inputs: ~18 % on a C8 encoder's feature maps, bilinear with a circular mask), and up
#: to ~80 % on uniform noise, whose interpolation loses most of the signal. The bound is ``max(rtol, INTERPOLATION_FACTOR * floor)`` where
#: ``floor`` is the actions' own round-trip error on the data checked (see :func:`tolerance_for`).
#: This only flags gross breakage: pass ``approx_rtol`` when you know your network's floor.
APPROXIMATE: dict[str, tuple[float, float]] = {
    "float16": (0.0, 0.5),
    "bfloat16": (0.0, 0.5),
    "float32": (0.0, 0.5),
    "float64": (0.0, 0.5),
}

#: Approximate elements may err by this multiple of the actions' round-trip interpolation error.
INTERPOLATION_FACTOR = 1.5


def degenerate_bound(dtype: Any) -> float:
    """The largest relative movement ``||g.x - x|| / ||x||`` of an input that counts as "unchanged":
    the rounding tolerance of exact elements in ``dtype`` (:data:`EXACT`: 1e-4 in float32, 1e-10 in
    float64). Below it even a broken model's response to ``g`` stays within what the check forgives
    as rounding, so such an element (the identity, an element that leaves the input invariant) is
    **degenerate**: no evidence of equivariance.

    >>> degenerate_bound("float32"), degenerate_bound("float64")
    (0.0001, 1e-10)
    """
    return EXACT[dtype_name(dtype)][1]


def tolerance_for(
    dtype: Any,
    exact: bool,
    *,
    atol: float | None = None,
    rtol: float | None = None,
    how: str = "",
    built_in: Any = None,
    interpolation_floor: float | None = None,
) -> Tolerance:
    """The tolerance for one group element.

    **Arguments:**

    - ``dtype``: the dtype the check ran in.
    - ``exact``: whether the element acts exactly on input and output.
    - ``atol`` / ``rtol``: overrides (either may be given alone); the ``why`` text says so.
    - ``how``: optional words on why the element is exact or not (e.g. ``"pixel permutation"``).
    - ``built_in``: the dtype the module's parameters were made in, when the check cast a deep copy
      up (e.g. float32 -> float64). Its parameters, and cached bases (escnn samples its kernel bases
      in float32), then hold that dtype's rounding, which no float64 arithmetic removes, so an exact
      element gets the tolerance of ``built_in``.
    - ``interpolation_floor``: for an approximate element ``g``, the actions' own error on the data,
      ``||g^-1.(g.x) - x|| / ||x||`` on the input plus the same on the output ``f(x)``. A correct
      network cannot beat the interpolation of the data it is checked on, so the default ``rtol``
      becomes ``max(rtol, INTERPOLATION_FACTOR * floor)`` (a user's ``rtol`` is kept as given).

    >>> print(tolerance_for("float32", True).why)  # doctest: +NORMALIZE_WHITESPACE
    float32, exact element: rounding only (default atol=0, rtol=0.0001, about 839 eps); bound
    rtol*max|g.f(x)| of each output field, no absolute floor (unit-free: scaling the output scales
    the bound); an exactly zero field must match exactly
    """
    name = dtype_name(dtype)
    eps = machine_epsilon(name)
    table = EXACT if exact else APPROXIMATE
    d_atol, d_rtol = table[name]
    upcast = ""
    if built_in is not None and machine_epsilon(built_in) > eps:
        built = dtype_name(built_in)
        if exact:
            d_atol, d_rtol = EXACT[built]
            eps = machine_epsilon(built)
        upcast = (f"; a {name} copy of a module built in {built}: its parameters and cached bases hold "
                  f"{built} rounding, so the {built} tolerance applies")
    kind = "exact element" if exact else "approximate element"
    if how:
        kind += f" ({how})"
    if exact:
        reason = "rounding only"
    else:
        reason = "the action interpolates, loose bound for gross breakage only"
        if interpolation_floor is not None and rtol is None:
            floor = check_finite_float(interpolation_floor, "interpolation_floor")
            reason += (f"; the actions' own round-trip interpolation error on these data is {floor:.3g}, "
                       f"allowed {INTERPOLATION_FACTOR:g}x that or {d_rtol:g}, whichever is larger")
            d_rtol = max(d_rtol, INTERPOLATION_FACTOR * floor)
    overridden = [k for k, v in (("atol", atol), ("rtol", rtol)) if v is not None]
    a = d_atol if atol is None else check_finite_float(atol, "atol")
    r = d_rtol if rtol is None else check_finite_float(rtol, "rtol")
    source = "user override of " + " and ".join(overridden) if overridden else "default"
    in_eps = f", about {r / eps:.0f} eps" if exact else ""
    scale = "max|g.f(x)|" if exact else "||g.f(x)||"
    if a == 0:
        rule = (f"; bound rtol*{scale} of each output field, no absolute floor (unit-free: scaling the output "
                "scales the bound); an exactly zero field must match exactly")
    else:
        rule = f"; bound atol + rtol*{scale}: atol={a:g} is an absolute floor in output units, not unit-free"
    why = f"{name}, {kind}: {reason} ({source} atol={a:g}, rtol={r:g}{in_eps}){upcast if exact else ''}{rule}"
    return Tolerance(atol=a, rtol=r, why=why, metric="max" if exact else "norm")
