"""The ``Tolerance`` value: a bound and the reason it was chosen, and the dtype facts it needs.

A :class:`Tolerance` is what a check was judged against (``atol``, ``rtol``, the metric and the
``why`` text); the policy that chooses one for a dtype and an element lives in
:mod:`eqcheck.check.tolerance`. The value lives here, beside the records that carry it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from eqcheck.errors import InvalidArgument, check_finite_float, check_one_of

__all__ = ["Tolerance", "machine_epsilon", "dtype_name"]

#: Machine epsilon (spacing of floats at 1.0) per dtype name.
_EPS = {
    "float16": 2.0**-10,
    "bfloat16": 2.0**-7,
    "float32": 2.0**-23,
    "float64": 2.0**-52,
}


def dtype_name(dtype: Any) -> str:
    """``torch.float32`` / ``"float32"`` / ``numpy.float32`` -> ``"float32"``."""
    s = str(dtype)
    for prefix in ("torch.", "<class 'numpy.", "numpy."):
        if s.startswith(prefix):
            s = s[len(prefix):]
    s = s.rstrip("'>")
    aliases = {"float": "float32", "double": "float64", "half": "float16"}
    return aliases.get(s, s)


def machine_epsilon(dtype: Any) -> float:
    """The spacing of floating-point numbers at 1.0 for ``dtype`` (``2**-23`` for float32)."""
    name = dtype_name(dtype)
    if name not in _EPS:
        raise InvalidArgument(
            f"dtype must be a floating-point dtype ({', '.join(_EPS)}), got dtype={dtype!r}"
        )
    return _EPS[name]


@dataclasses.dataclass(frozen=True)
class Tolerance:
    """A tolerance and the reason it was chosen.

    **Arguments:**

    - ``atol``: absolute tolerance (in the output's units).
    - ``rtol``: relative tolerance (a fraction of the reference output's scale).
    - ``why``: human text, e.g. ``"float32, exact element (pixel permutation): rounding only"``.
    - ``metric``: ``"max"`` (worst entry vs ``max|b|``) or ``"norm"`` (``||a-b||`` vs ``||b||``).
    """

    atol: float
    rtol: float
    why: str
    metric: str = "max"

    def __post_init__(self) -> None:
        for name in ("atol", "rtol"):
            v = check_finite_float(getattr(self, name), name)
            if v < 0:
                raise InvalidArgument(f"{name} must be >= 0, got {name}={v}")
        check_one_of(self.metric, ("max", "norm"), "metric")

    def bound(self, scale: float, n: int = 1) -> float:
        """The largest allowed error for an output of scale ``scale`` (``max|b|`` or ``||b||``).

        ``n`` is the number of output entries (the norm metric scales ``atol`` by ``sqrt(n)``).
        """
        if self.metric == "max":
            return self.atol + self.rtol * scale
        return self.atol * math.sqrt(max(n, 1)) + self.rtol * scale

    def to_json(self) -> dict[str, Any]:
        """``{"atol", "rtol", "why", "metric"}`` (docs/RESULTS_SCHEMA.md)."""
        return {"atol": self.atol, "rtol": self.rtol, "why": self.why, "metric": self.metric}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "Tolerance":
        return cls(atol=d["atol"], rtol=d["rtol"], why=d["why"], metric=d.get("metric", "max"))
