"""What one comparison measured, without the verdict: :class:`Figures`.

A comparison of ``a = f(rho_in(g) x)`` with ``b = rho_out(g) f(x)`` gives numbers
(:func:`eqcheck.check.measure.measure_error`); whether they pass is a separate step
(:func:`verdict`: the judged error ``ratio``, the error over the largest error its tolerance
allows, is at most 1). The records that carry a verdict
(:class:`~eqcheck.results.checks.ElementRecord`, :class:`~eqcheck.results.layers.LayerRecord`,
:class:`~eqcheck.results.layers.FieldRecord`) are built from figures and a verdict.

The identity of the rule: an element passes iff ``ratio <= 1`` iff ``error <= bound``.
"""

from __future__ import annotations

import dataclasses

__all__ = ["Figures", "verdict"]


@dataclasses.dataclass(frozen=True)
class Figures:
    """The figures of one comparison (definitions in :class:`~eqcheck.results.checks.ElementRecord`):
    ``abs_max``, ``abs_mean``, ``rel_max``, ``rel_mean``, ``rel_norm``, ``eps_units`` (``rel_max``
    over the dtype's epsilon), ``ratio`` (the judged error over its bound), ``worst_index``.

    For a structured output (a tuple, dict, named tuple or dataclass), each figure is the maximum
    over the fields, ``fields`` holds each field's own :class:`Figures` (keyed by its path) and
    ``worst_field`` names the field of ``worst_index``; both are None for a single tensor.
    ``note`` says when a field was exactly zero on both sides (nothing measured)."""

    abs_max: float
    abs_mean: float
    rel_max: float
    rel_mean: float
    rel_norm: float
    eps_units: float
    ratio: float
    worst_index: list[int] | None = None
    fields: dict[str, "Figures"] | None = None
    worst_field: str | None = None
    note: str = ""

    def summary(self) -> dict:
        """The element-level figures as keyword arguments of a record (``fields`` excluded)."""
        return dict(abs_max=self.abs_max, abs_mean=self.abs_mean, rel_max=self.rel_max, rel_mean=self.rel_mean,
                    rel_norm=self.rel_norm, eps_units=self.eps_units, ratio=self.ratio,
                    worst_index=self.worst_index, worst_field=self.worst_field)


def verdict(ratio: float | None) -> str:
    """``"passed"`` when the judged error is within its bound (``ratio <= 1``), else ``"failed"``."""
    return "passed" if ratio is not None and ratio <= 1.0 else "failed"
