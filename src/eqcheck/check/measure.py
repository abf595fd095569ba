"""Measuring one comparison: ``a = f(rho_in(g) x)`` against ``b = rho_out(g) f(x)``.

Per tensor leaf (field) of the output, with the difference taken in float64:

* ``abs_max = max_i |a_i - b_i|``, ``abs_mean = mean_i |a_i - b_i|``;
* ``rel_max = max_i |a_i - b_i| / max_i |b_i|`` (the worst entry against the field's scale:
  dividing entry by entry would blow up near zero), ``rel_mean = mean|a-b| / mean|b|``,
  ``rel_norm = ||a - b||_2 / ||b||_2``;
* ``ratio``: the judged error (``abs_max`` for the tolerance metric ``"max"``, ``||a-b||`` for
  ``"norm"``) over :meth:`Tolerance.bound <eqcheck.check.tolerance.Tolerance.bound>` of the field's
  scale. The element passes when every field's ratio is at most 1; that judgement is not made
  here (:func:`eqcheck.results.figures.verdict`): measuring returns figures only
  (:class:`~eqcheck.results.figures.Figures`).

Every figure is relative to the field's own scale, so scaling an output (or one field of a
structured output) by ``c`` leaves the figures, and the verdict, unchanged. **Zero rule:** a field
whose reference ``b`` is exactly zero has no scale: it agrees (ratio 0) only if ``a`` is exactly
zero too, else its relative error is infinite. When *every* field is exactly zero on both sides
(:func:`all_zero`) a comparison measured nothing, and a check made only of such must not pass.
"""

from __future__ import annotations

import math
from typing import Any

import torch

from eqcheck.errors import EqcheckError
from eqcheck.results.figures import Figures
from eqcheck.check.tolerance import Tolerance, machine_epsilon
from eqcheck.util.trees import named_parts, parts

__all__ = ["measure_error", "all_zero", "round_trip", "ratio_of", "unravel", "movement"]


def unravel(flat: int, shape: tuple[int, ...]) -> list[int]:
    """The multi-index of entry ``flat`` of a C-ordered tensor of ``shape``:
    ``flat = sum_k idx[k] * prod(shape[k+1:])``. Integer arithmetic, not ``torch.unravel_index``,
    which imports sympy (about 480 modules, a second on the first check)."""
    idx: list[int] = []
    for n in reversed(shape):
        flat, r = divmod(flat, n)
        idx.append(r)
    return idx[::-1]


def ratio_of(num: float, den: float) -> float:
    """``num / den`` with ``0 / 0 = 0`` (exact agreement) and ``x / 0 = inf`` for ``x > 0``."""
    return 0.0 if num == 0 else (num / den if den > 0 else math.inf)


def _field(ta: torch.Tensor, tb: torch.Tensor, tolerance: Tolerance) -> tuple[dict[str, float], str, torch.Tensor]:
    da, db = ta.detach().to(torch.float64), tb.detach().to(torch.float64)
    d = (da - db).abs()
    n = d.numel()
    abs_max, abs_mean = float(d.max()), float(d.mean())
    bb = db.abs()
    scale_max, scale_mean = float(bb.max()), float(bb.mean())
    norm_d, norm_b = float(torch.linalg.vector_norm(d)), float(torch.linalg.vector_norm(db))
    err, scale = (abs_max, scale_max) if tolerance.metric == "max" else (norm_d, norm_b)
    figs = dict(abs_max=abs_max, abs_mean=abs_mean, rel_max=ratio_of(abs_max, scale_max),
                rel_mean=ratio_of(abs_mean, scale_mean), rel_norm=ratio_of(norm_d, norm_b),
                ratio=ratio_of(err, tolerance.bound(scale, n)))
    zero = scale_max == 0 and abs_max == 0
    return figs, "exactly zero on both sides: nothing measured" if zero else "", d


def measure_error(a: Any, b: Any, dtype: Any, tolerance: Tolerance) -> Figures:
    """Compare ``a = f(g.x)`` with ``b = g.f(x)`` (tensors, or trees of tensors of equal shapes:
    tuples, dicts, named tuples, dataclasses).

    Returns the :class:`~eqcheck.results.figures.Figures` (definitions in
    :class:`~eqcheck.results.checks.ElementRecord`; for a tree, the maxima over its fields, each
    measured against its own scale, with ``fields``: ``{path: Figures}``, None for a single tensor,
    and ``worst_field``: the path of ``worst_index``'s field), and no verdict. Fields with no
    entries are skipped (the check refuses empty outputs before measuring). Raises
    :class:`~eqcheck.errors.EqcheckError` when the trees or shapes differ.
    """
    pa, pb = named_parts(a), named_parts(b)
    if [p for p, _ in pa] != [p for p, _ in pb]:
        raise EqcheckError(
            f"the output has fields {[p for p, _ in pa] or 'none'} on the transformed input but "
            f"{[p for p, _ in pb] or 'none'} on x: f changed the structure of its output"
        )
    figs: dict[str, Any] = dict(abs_max=0.0, abs_mean=0.0, rel_max=0.0, rel_mean=0.0, rel_norm=0.0, ratio=0.0)
    structured = len(pa) > 1 or (len(pa) == 1 and pa[0][0] != "")
    fields: dict[str, Figures] = {}
    worst_index: list[int] | None = None
    worst_field: str | None = None
    worst_ratio = -1.0
    for i, ((path, ta), (_, tb)) in enumerate(zip(pa, pb)):
        if ta.shape != tb.shape:
            where = f"[{path!r}]" if structured else ""
            raise EqcheckError(
                f"f changed shape: f(g.x){where} has shape {tuple(ta.shape)} but g.f(x){where} has shape "
                f"{tuple(tb.shape)}"
            )
        if ta.numel() == 0:
            continue
        one, note, d = _field(ta, tb, tolerance)
        idx = unravel(int(torch.argmax(d)), tuple(d.shape))
        fields[path] = Figures(eps_units=one["rel_max"] / machine_epsilon(dtype), worst_index=idx, note=note, **one)
        for k, v in one.items():
            figs[k] = max(figs[k], v)
        if one["ratio"] > worst_ratio:
            worst_ratio = one["ratio"]
            worst_index = ([i] if len(pa) > 1 else []) + idx
            worst_field = path if structured else None
    return Figures(eps_units=figs["rel_max"] / machine_epsilon(dtype), worst_index=worst_index,
                   fields=fields if structured else None, worst_field=worst_field, **figs)


def all_zero(a: Any, b: Any) -> bool:
    """True when every entry of ``a`` and ``b`` (trees with at least one entry) is exactly zero."""
    leaves = [t for _, t in named_parts(a) + named_parts(b) if t.numel()]
    return bool(leaves) and all(not bool(t.detach().ne(0).any()) for t in leaves)


def movement(x: Any, gx: Any) -> float:
    """``||g.x - x|| / ||x||``: how far an element moved the input ``x`` (``gx = action(g, x)``), the
    largest over the tensor leaves, each in float64 from the check's dtype (a leaf that is exactly
    zero moves nowhere; leaves whose shapes differ moved "infinitely": never degenerate)."""
    pa, pb = named_parts(x), named_parts(gx)
    if [p for p, _ in pa] != [p for p, _ in pb]:
        return math.inf
    worst = 0.0
    for (_, a), (_, b) in zip(pa, pb):
        if a.shape != b.shape:
            return math.inf
        da, db = a.detach().to(torch.float64), b.detach().to(torch.float64)
        den = float(torch.linalg.vector_norm(da))
        if den > 0:
            worst = max(worst, float(torch.linalg.vector_norm(db - da)) / den)
        elif bool(db.ne(0).any()):
            return math.inf
    return worst


def round_trip(action: Any, g: Any, z: Any, gz: Any) -> float:
    """``||g^-1.(g.z) - z|| / ||z||`` (max over tensor leaves): the action's own interpolation
    loss on the data ``z`` (``gz = action(g, z)``), a floor no correct network can beat."""
    back = parts(action(g.inverse(), gz))
    worst = 0.0
    for t, ref in zip(back, parts(action.mask(z))):
        dd, r = t.detach().to(torch.float64), ref.detach().to(torch.float64)
        den = float(torch.linalg.vector_norm(r))
        if den > 0:
            worst = max(worst, float(torch.linalg.vector_norm(dd - r)) / den)
    return worst
