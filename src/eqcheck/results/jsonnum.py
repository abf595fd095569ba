"""Numbers in strict JSON: NaN and infinities are written as the strings ``"nan"``, ``"inf"``,
``"-inf"`` (docs/RESULTS_SCHEMA.md), and read back as floats.

>>> num_to_json(float("inf")), num_from_json("inf")
('inf', inf)
"""

from __future__ import annotations

from typing import Any

__all__ = ["num_to_json", "num_from_json"]


def num_to_json(x: float | None) -> float | None | str:
    """A float for JSON: ``None`` stays ``None``, NaN and infinities become strings."""
    if x is None:
        return None
    x = float(x)
    if x != x:
        return "nan"
    if x in (float("inf"), float("-inf")):
        return "inf" if x > 0 else "-inf"
    return x


def num_from_json(x: Any) -> float | None:
    """The inverse of :func:`num_to_json`."""
    if x is None:
        return None
    return float(x)
