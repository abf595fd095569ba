"""Declarations: which action acts on a model's input and output.

A check of ``f(rho_in(g) x) == rho_out(g) f(x)`` needs ``rho_in`` and ``rho_out``. They are given
(an eqcheck :class:`~eqcheck.actions.Action`), or read from the model:

* escnn modules: their ``in_type`` / ``out_type`` (``FieldType`` -> ``FieldTypeAction``);
* other modules: ``in_rep`` / ``out_rep`` attributes holding an Action, an eqcheck
  Representation or an emlp ``Rep`` (-> ``RepAction`` on the flattened trailing axes whose size
  is the representation's dimension, their shape read from the data: ``954 * V`` on
  ``(B, 954, 3)``);
* a mapping ``{field: declaration}`` declares structured data (-> ``Structured``, one action per
  field, each fitted to that field's data).

Actions are cached per declaration object (and trailing shape): they cache their matrices, which
escnn and emlp build slowly.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import torch

from eqcheck import actions
from eqcheck.errors import InvalidArgument
from eqcheck.util.runtime import is_field_type
from eqcheck.util.trees import fields_of

__all__ = [
    "is_declaration",
    "as_action",
    "infer_declaration",
    "infer_declarations",
    "infer_actions",
    "exactness",
    "first_declared",
]

_FIELD_ACTIONS: dict[int, tuple[Any, Any]] = {}
_REP_ACTIONS: dict[tuple[int, tuple[int, ...] | None], tuple[Any, Any]] = {}


def _cached(store: dict, key: Any, decl: Any, build: Callable[[], Any]) -> Any:
    """One action per declaration object (and shape), keyed by ``id`` (escnn's ``__hash__`` is
    slow) and guarded by identity."""
    hit = store.get(key)
    if hit is None or hit[0] is not decl:
        hit = store[key] = (decl, build())
        if len(store) > 256:
            store.pop(next(iter(store)))
    return hit[1]


def _trailing_shape(dim: int, like: Any) -> tuple[int, ...] | None:
    """The trailing axes of ``like`` that flatten to ``dim`` (None when ``like`` ends with ``dim``
    or no trailing axes fit)."""
    if not isinstance(like, torch.Tensor) or like.dim() == 0 or like.shape[-1] == dim:
        return None
    prod = 1
    for k in range(1, like.dim() + 1):
        prod *= like.shape[-k]
        if prod == dim:
            return tuple(like.shape[-k:])
        if prod > dim:
            break
    return None


def is_declaration(decl: Any) -> bool:
    """True for a declaration that is not an Action yet (a bare Representation, an emlp Rep, a
    mapping of declarations): its action is fitted to the data it meets (see :func:`as_action`)."""
    return decl is not None and not isinstance(decl, actions.Action) and not is_field_type(decl)


def as_action(decl: Any, what: str = "representation", like: Any = None) -> Any:
    """An eqcheck Action from a declaration: an Action passes through; an escnn ``FieldType`` gives
    ``FieldTypeAction``; an eqcheck Representation or an emlp ``Rep`` gives ``RepAction`` on the
    flattened trailing axes, their shape read from ``like`` when it is given (e.g. ``954 * V`` on
    vertices ``(B, 954, 3)``); a mapping gives ``Structured``, each field fitted to ``like``'s."""
    if isinstance(decl, actions.Action):
        return decl
    if is_field_type(decl):
        return _cached(_FIELD_ACTIONS, id(decl), decl, lambda: actions.FieldTypeAction(decl))
    if isinstance(decl, Mapping):
        have = fields_of(like) or {}
        return actions.Structured({str(k): as_action(v, f"{what}[{k!r}]", like=have.get(str(k)))
                                   for k, v in decl.items()})
    if decl is not None and (hasattr(decl, "dim") or hasattr(decl, "rho_dense")):
        base = _cached(_REP_ACTIONS, (id(decl), None), decl, lambda: actions.RepAction(decl))
        shape = _trailing_shape(base.dim, like)
        if shape is None:
            return base
        return _cached(_REP_ACTIONS, (id(decl), shape), decl, lambda: actions.RepAction(decl, shape=shape))
    raise InvalidArgument(
        f"{what}: expected an eqcheck Action, an escnn FieldType, an eqcheck Representation, an "
        f"emlp Rep or a mapping of them (one per field), got {decl!r} of type {type(decl).__name__}"
    )


def first_declared(obj: Any, attrs: tuple[str, ...]) -> Any:
    """The first of ``obj``'s attributes ``attrs`` that is set (not None), or None."""
    for a in attrs:
        v = getattr(obj, a, None)
        if v is not None:
            return v
    return None


_SIDES = {"in": ("in_type", "in_rep"), "out": ("out_type", "out_rep")}


def infer_declaration(fn: Any, given: Any, side: str) -> Any:
    """One side's declaration (``side`` ``"in"`` or ``"out"``): ``given``, else ``fn``'s escnn
    ``in_type`` / ``out_type`` or declared ``in_rep`` / ``out_rep``; raises naming what to add."""
    attrs = _SIDES[side]
    if given is None:
        given = first_declared(fn, attrs)
    if given is None:
        raise InvalidArgument(
            f"{side}_action is missing: pass {side}_action=... (an eqcheck Action), or give "
            f"{type(fn).__name__} an escnn `{attrs[0]}` or an `{attrs[1]}` attribute"
        )
    return given


def infer_declarations(fn: Any, in_action: Any = None, out_action: Any = None) -> tuple[Any, Any]:
    """The input and output declarations (:func:`infer_declaration` of each side)."""
    return infer_declaration(fn, in_action, "in"), infer_declaration(fn, out_action, "out")


def infer_actions(fn: Any, in_action: Any = None, out_action: Any = None) -> tuple[Any, Any]:
    """The input and output actions (:func:`infer_declarations` converted by :func:`as_action`)."""
    a, b = infer_declarations(fn, in_action, out_action)
    return as_action(a, "in_action"), as_action(b, "out_action")


def exactness(in_action: Any, out_action: Any, g: Any) -> tuple[bool, str]:
    """Whether ``g`` acts exactly on both sides, and the words that say so."""
    ein, eout = bool(in_action.is_exact(g)), bool(out_action.is_exact(g))
    if ein and eout:
        return True, f"{g.label} acts exactly on input and output"
    which = [n for n, e in (("input", ein), ("output", eout)) if not e]
    return False, f"{g.label} interpolates on the {' and '.join(which)}"
