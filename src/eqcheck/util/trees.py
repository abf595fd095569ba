"""Tensor trees: the data a check feeds to a model and reads back.

A *tree* is a tensor, an escnn ``GeometricTensor`` (read as its tensor), a tuple or list of trees,
a named tuple, a mapping (``dict``) or a dataclass instance whose fields are trees, or a Python
number. Its *leaves* are read in a fixed order, each with a *path* naming where it sits
(``""`` for a bare tensor, ``"0"`` / ``"1"`` for tuple items, ``"forces"`` for a field,
``"0.energy"`` nested). Checks measure an output leaf by leaf, so that structured outputs
(positions, energy and forces of a molecule) are judged and reported field by field.

Every function here is pure: trees are never modified in place, rebuilt ones have the same type.

>>> import torch
>>> [p for p, _ in named_parts({"energy": torch.zeros(2), "forces": torch.ones(2, 5, 3)})]
['energy', 'forces']
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import torch

from eqcheck.errors import EqcheckError

__all__ = [
    "is_geometric_tensor",
    "unwrap",
    "fields_of",
    "rebuild",
    "named_parts",
    "parts",
    "map_tensors",
    "cast",
    "first_float_dtype",
    "numel",
    "nonfinite",
]


def is_geometric_tensor(y: Any) -> bool:
    """True for an escnn ``GeometricTensor`` (duck-typed: ``.tensor`` and ``.type``; escnn is
    never imported here: importing it switches jax to float64 process-wide)."""
    return isinstance(getattr(y, "tensor", None), torch.Tensor) and hasattr(y, "type")


def _is_namedtuple(y: Any) -> bool:
    return isinstance(y, tuple) and hasattr(y, "_fields")


def fields_of(y: Any) -> dict[str, Any] | None:
    """The named fields of a mapping, named tuple or dataclass instance, in order; else None."""
    if isinstance(y, Mapping):
        return {str(k): v for k, v in y.items()}
    if _is_namedtuple(y):
        return dict(zip(y._fields, y))
    if dataclasses.is_dataclass(y) and not isinstance(y, type):
        return {f.name: getattr(y, f.name) for f in dataclasses.fields(y)}
    return None


def rebuild(y: Any, new: Mapping[str, Any]) -> Any:
    """``y`` (a mapping, named tuple or dataclass) with the fields in ``new`` replaced; same type."""
    if isinstance(y, Mapping):
        keys = {str(k): k for k in y}
        out = dict(y)
        for k, v in new.items():
            out[keys.get(k, k)] = v
        try:
            return type(y)(out)
        except TypeError:  # a Mapping type that cannot be built from a dict: hand back a dict
            return out
    if _is_namedtuple(y):
        return y._replace(**new)
    if dataclasses.is_dataclass(y) and not isinstance(y, type):
        return dataclasses.replace(y, **new)
    raise EqcheckError(f"expected a mapping, a named tuple or a dataclass, got {type(y).__name__}")


def map_tensors(fn: Callable[[torch.Tensor], Any], y: Any) -> Any:
    """``y`` with every tensor leaf ``t`` replaced by ``fn(t)`` (other leaves kept)."""
    if isinstance(y, torch.Tensor):
        return fn(y)
    fields = fields_of(y)
    if fields is not None:
        return rebuild(y, {k: map_tensors(fn, v) for k, v in fields.items()})
    if isinstance(y, (tuple, list)):
        return type(y)(map_tensors(fn, v) for v in y)
    return y


def unwrap(y: Any) -> Any:
    """GeometricTensor -> its tensor, through tuples, lists, named tuples and mappings; tensors and
    other objects unchanged (dataclasses are read field by field by :func:`named_parts`)."""
    if isinstance(y, torch.Tensor):
        return y
    if is_geometric_tensor(y):
        return y.tensor
    if _is_namedtuple(y):
        return type(y)(*(unwrap(v) for v in y))
    if isinstance(y, (tuple, list)):
        return type(y)(unwrap(v) for v in y)
    if isinstance(y, Mapping):
        return rebuild(y, {str(k): unwrap(v) for k, v in y.items()})
    return y


def _leaves(y: Any, path: str, with_numbers: bool = True) -> Iterator[tuple[str, torch.Tensor]]:
    if isinstance(y, torch.Tensor):
        yield path, y
        return
    if is_geometric_tensor(y):
        yield path, y.tensor
        return
    if isinstance(y, numbers.Number) and not isinstance(y, bool):
        if with_numbers:
            yield path, torch.as_tensor(y, dtype=torch.float64)
        return
    fields = fields_of(y)
    if fields is not None:
        for k, v in fields.items():
            if v is not None:
                yield from _leaves(v, f"{path}.{k}" if path else k, with_numbers)
        return
    if isinstance(y, (tuple, list)):
        for i, v in enumerate(y):
            yield from _leaves(v, f"{path}.{i}" if path else str(i), with_numbers)
        return
    where = f" (at {path!r})" if path else ""
    raise EqcheckError(
        f"expected the function to return a tensor, a GeometricTensor, or a tuple, dict, named tuple "
        f"or dataclass of them, got {type(y).__name__}{where}"
    )


def named_parts(y: Any) -> list[tuple[str, torch.Tensor]]:
    """The tensor leaves of ``y`` in order, with their paths (``[("", y)]`` for a tensor).
    ``None`` fields are skipped; numbers become 0-d float64 tensors; anything else raises
    :class:`~eqcheck.errors.EqcheckError` naming the path."""
    return list(_leaves(y, ""))


def parts(y: Any) -> list[torch.Tensor]:
    """The tensor leaves of ``y`` in order (see :func:`named_parts`)."""
    return [t for _, t in _leaves(y, "")]


def cast(x: Any, dtype: torch.dtype | None, device: torch.device | None) -> Any:
    """``x`` with floating tensors in ``dtype`` (when given) and every tensor on ``device``."""

    def one(t: torch.Tensor) -> torch.Tensor:
        if t.is_floating_point() and dtype is not None:
            t = t.to(dtype)
        return t if device is None else t.to(device)

    return map_tensors(one, x)


def first_float_dtype(x: Any) -> torch.dtype | None:
    """The dtype of the first floating tensor leaf of ``x`` (None when there is none)."""
    try:
        for _, t in _leaves(x, "", with_numbers=False):
            if t.is_floating_point():
                return t.dtype
    except EqcheckError:
        pass
    return None


def numel(x: Any) -> int:
    """The number of entries over all tensor leaves of ``x``."""
    return sum(t.numel() for _, t in named_parts(x))


def nonfinite(named: list[tuple[str, torch.Tensor]]) -> str:
    """A description of the NaN / Inf entries of the given leaves ("" when all are finite)."""
    bad = []
    several = len(named) > 1
    for path, t in named:
        if t.is_floating_point() or t.is_complex():
            nan, inf = int(torch.isnan(t).sum()), int(torch.isinf(t).sum())
            if nan or inf:
                where = f"output {path}: " if several else ""
                bad.append(f"{where}{nan} NaN and {inf} Inf of {t.numel()} entries")
    return "; ".join(bad)
