"""eqcheck's error hierarchy and the argument validators shared by its modules.

Every error eqcheck raises on bad input derives from :class:`EqcheckError`. Messages say what was
expected, what was found, and how to fix it. The ``check_*`` helpers (after hypothesis's
``internal/validation.py``) raise :class:`InvalidArgument` naming the argument and its value.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = [
    "EqcheckError",
    "InvalidArgument",
    "ShapeMismatch",
    "check_type",
    "check_int",
    "check_positive_int",
    "check_finite_float",
    "check_one_of",
    "check_ndim_at_least",
    "check_dim_size",
    "check_trailing_shape",
    "check_floating",
]


class EqcheckError(Exception):
    """Base class of every error eqcheck raises on purpose."""


class InvalidArgument(EqcheckError, ValueError):
    """An argument has the wrong type or value (the message names it and its value)."""


class ShapeMismatch(EqcheckError, ValueError):
    """A tensor's shape does not fit the action or representation (the message names both sides)."""


def _typename(t: Any) -> str:
    if isinstance(t, tuple):
        return " or ".join(_typename(x) for x in t)
    return getattr(t, "__name__", repr(t))


def check_type(value: Any, typ: type | tuple[type, ...], name: str) -> None:
    """Raise :class:`InvalidArgument` unless ``isinstance(value, typ)``."""
    if not isinstance(value, typ):
        raise InvalidArgument(
            f"{name} must be {_typename(typ)}, got {value!r} of type {type(value).__name__}"
        )


def check_int(value: Any, name: str) -> int:
    """Return ``value`` as an ``int``; raise :class:`InvalidArgument` for non-integers (and bools)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidArgument(f"{name} must be an integer, got {value!r} of type {type(value).__name__}")
    return int(value)


def check_positive_int(value: Any, name: str, minimum: int = 1) -> int:
    """Return ``value`` as an ``int >= minimum``; raise :class:`InvalidArgument` otherwise."""
    v = check_int(value, name)
    if v < minimum:
        raise InvalidArgument(f"{name} must be an integer >= {minimum}, got {name}={v}")
    return v


def check_finite_float(value: Any, name: str) -> float:
    """Return ``value`` as a finite ``float``; raise :class:`InvalidArgument` otherwise."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidArgument(f"{name} must be a real number, got {value!r} of type {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise InvalidArgument(f"{name} must be finite, got {name}={v}")
    return v


def check_one_of(value: Any, options: Iterable[Any], name: str) -> Any:
    """Return ``value`` if it is one of ``options``; raise :class:`InvalidArgument` listing them."""
    opts = list(options)
    if value not in opts:
        raise InvalidArgument(f"{name} must be one of {opts!r}, got {name}={value!r}")
    return value


def check_ndim_at_least(shape: Sequence[int], ndim: int, what: str, layout: str) -> None:
    """Raise :class:`ShapeMismatch` if ``shape`` has fewer than ``ndim`` axes.

    ``what`` names the thing checked (e.g. "ImageRotation input"), ``layout`` the expected layout
    (e.g. "(..., C, H, W)").
    """
    if len(shape) < ndim:
        raise ShapeMismatch(
            f"{what}: expected a tensor of shape {layout} (at least {ndim} axes), "
            f"got shape {tuple(shape)} with {len(shape)} axes"
        )


def check_dim_size(shape: Sequence[int], axis: int, size: int, what: str, hint: str = "") -> None:
    """Raise :class:`ShapeMismatch` unless ``shape[axis] == size``; ``hint`` says how to fix it."""
    found = shape[axis]
    if found != size:
        msg = f"{what}: expected size {size} on axis {axis}, got {found} (shape {tuple(shape)})"
        if hint:
            msg += f"; {hint}"
        raise ShapeMismatch(msg)


def check_trailing_shape(shape: Sequence[int], expected: Sequence[int], what: str) -> None:
    """Raise :class:`ShapeMismatch` unless ``shape`` ends with ``expected``."""
    expected = tuple(expected)
    k = len(expected)
    if len(shape) < k or tuple(shape[len(shape) - k:]) != expected:
        raise ShapeMismatch(
            f"{what}: expected trailing shape {expected} (layout (..., "
            f"{', '.join(str(e) for e in expected)})), got shape {tuple(shape)}"
        )


def check_floating(x: Any, what: str) -> None:
    """Raise :class:`InvalidArgument` unless ``x`` is a floating-point torch tensor."""
    import torch

    if not isinstance(x, torch.Tensor):
        raise InvalidArgument(f"{what}: expected a torch.Tensor, got {type(x).__name__}")
    if not x.is_floating_point():
        raise InvalidArgument(
            f"{what}: expected a floating-point tensor (float32 or float64), got dtype {x.dtype}; "
            f"convert it with x.float()"
        )
