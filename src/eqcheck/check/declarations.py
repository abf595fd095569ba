"""Declarations: which action acts on a model's input and output.

A check of ``f(rho_in(g) x) == rho_out(g) f(x)`` needs ``rho_in`` and ``rho_out``. They are given
(an eqcheck :class:`~eqcheck.actions.Action`, or any declaration below), or read from the model,
first found first (:func:`module_declarations`):

1. ``eqcheck.declare(module, in_rep, out_rep)``: the user's own declaration, for any module
   (also a submodule, for :func:`eqcheck.trace_equivariance`);
2. escnn modules: their ``in_type`` / ``out_type`` (``FieldType`` -> ``FieldTypeAction``);
3. ``in_rep`` / ``out_rep`` attributes (eqhand's stages);
4. e3nn modules: ``irreps_in`` / ``irreps_out``, ``irreps_in1`` / ``irreps_in2`` (tensor products,
   called ``m(x1, x2)``), ``irreps`` (``BatchNorm``), ``irreps_outs`` (``Extract``), read as
   e3nn's own ``assert_equivariant`` reads them (:func:`eqcheck.interop.e3nn.module_irreps`);
5. emlp: ``rep_in`` / ``rep_out`` holding emlp reps (``emlp.nn.pytorch.EMLP``).

A declaration is an Action, an escnn ``FieldType``, an eqcheck Representation or **its text**
(``"O(3): 4x0e + 2x1o"``, ``"C8: regular"``; a bare e3nn string ``"4x0e + 2x1o"`` is of O(3)), an
e3nn ``Irreps``, an escnn or emlp representation (-> ``RepAction`` on the flattened trailing axes
whose size is the representation's dimension, their shape read from the data: ``954 * V`` on
``(B, 954, 3)``), a tuple of declarations (-> ``Pair``: several inputs or outputs) or a mapping
``{field: declaration}`` (-> ``Structured``, one action per field, each fitted to that field's
data).

Actions are cached per declaration object (and trailing shape): they cache their matrices, which
escnn and emlp build slowly.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

import torch

from eqcheck import actions
from eqcheck.errors import EqcheckError, InvalidArgument
from eqcheck.interop.e3nn import is_e3nn_irreps, module_irreps
from eqcheck.interop.emlp import module_reps
from eqcheck.util.runtime import is_escnn_module, is_field_type, walk
from eqcheck.util.trees import fields_of

__all__ = [
    "Declaration",
    "declare",
    "module_declarations",
    "declared_submodules",
    "blame_readiness",
    "undeclared_message",
    "HOW_TO_DECLARE",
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


def _cached(store: dict, key: Any, decl: Any, build: Callable[[], Any], same: bool = True) -> Any:
    """One action per declaration object (and shape), keyed by ``id`` (escnn's ``__hash__`` is
    slow) and guarded by identity (``same=False``: by the key alone, for texts)."""
    hit = store.get(key)
    if hit is None or (same and hit[0] is not decl):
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
    """True for a declaration that is not an Action yet (a bare Representation or its text, an
    e3nn Irreps, an emlp Rep, a tuple or mapping of declarations): its action is fitted to the data
    it meets (see :func:`as_action`)."""
    return decl is not None and not isinstance(decl, actions.Action) and not is_field_type(decl)


def is_composite(decl: Any) -> bool:
    """True for a tuple / list (several inputs or outputs) or mapping (fields) of declarations:
    fitted to the whole data, part by part (an e3nn ``Irreps``, a tuple itself, is one declaration)."""
    return isinstance(decl, Mapping) or (isinstance(decl, (tuple, list)) and not is_e3nn_irreps(decl))


def _text(text: str, what: str) -> Any:
    """The representation a text names: ``"<group>: <sum>"``, or a bare e3nn Irreps string (O(3))."""
    try:
        return actions.RepAction(text).rep
    except EqcheckError as e:
        raise InvalidArgument(
            f"{what}: cannot read the representation {text!r}: {e}. Write it as '<group>: <sum>' "
            f"('O(3): 4x0e + 2x1o', 'C8: regular', 'SO(3): 2*irrep(1)') or as a bare e3nn Irreps "
            f"string ('4x0e + 2x1o', of O(3))"
        ) from None


def as_action(decl: Any, what: str = "representation", like: Any = None) -> Any:
    """An eqcheck Action from a declaration: an Action passes through; an escnn ``FieldType`` gives
    ``FieldTypeAction``; an eqcheck Representation or an emlp ``Rep`` gives ``RepAction`` on the
    flattened trailing axes, their shape read from ``like`` when it is given (e.g. ``954 * V`` on
    vertices ``(B, 954, 3)``); a mapping gives ``Structured``, each field fitted to ``like``'s."""
    if isinstance(decl, actions.Action):
        return decl
    if isinstance(decl, str):
        rep = _text(decl, what)
        return _cached(_REP_ACTIONS, ("text", decl, _trailing_shape(rep.dim, like)), rep,
                       lambda: _rep_action(rep, like), same=False)
    if is_field_type(decl):
        return _cached(_FIELD_ACTIONS, id(decl), decl, lambda: actions.FieldTypeAction(decl))
    if isinstance(decl, Mapping):
        have = fields_of(like) or {}
        return actions.Structured({str(k): as_action(v, f"{what}[{k!r}]", like=have.get(str(k)))
                                   for k, v in decl.items()})
    if is_composite(decl):
        if len(decl) < 2:
            raise InvalidArgument(f"{what}: a tuple of declarations needs at least two (one per input or "
                                  f"output), got {len(decl)}; pass the declaration itself for one")
        parts = list(like) if isinstance(like, (tuple, list)) and len(like) == len(decl) else [None] * len(decl)
        return actions.Pair(*[as_action(d, f"{what}[{i}]", like=p) for i, (d, p) in enumerate(zip(decl, parts))])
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


def _rep_action(rep: Any, like: Any) -> Any:
    shape = _trailing_shape(rep.dim, like)
    return actions.RepAction(rep) if shape is None else actions.RepAction(rep, shape=shape)


def first_declared(obj: Any, attrs: tuple[str, ...]) -> Any:
    """The first of ``obj``'s attributes ``attrs`` that is set (not None), or None."""
    for a in attrs:
        v = getattr(obj, a, None)
        if v is not None:
            return v
    return None


#: Every way to declare a model's actions, in the words of the error for an undeclared model.
HOW_TO_DECLARE = (
    "pass in_action=... and out_action=... (an eqcheck Action, a representation such as "
    "RepAction('O(3): 4x0e + 2x1o'), or its text 'O(3): 4x0e + 2x1o'); or call "
    "eqcheck.declare(model, in_rep, out_rep) once (also for submodules, so trace_equivariance can blame "
    "them); or give the model attributes: escnn `in_type` / `out_type` (FieldTypes), `in_rep` / "
    "`out_rep`, e3nn `irreps_in` / `irreps_out` (or `irreps_in1` / `irreps_in2` for m(x1, x2)), or emlp "
    "`rep_in` / `rep_out`"
)

#: The attribute :func:`declare` sets.
_ATTR = "eqcheck_declaration"


@dataclasses.dataclass(frozen=True)
class Declaration:
    """How a module's input and output transform: ``in_rep`` / ``out_rep`` (declarations, see the
    module docstring; ``in_rep`` None when only the output is known) and where they were read
    (``source``: ``"declare"``, ``"escnn"``, ``"attributes"``, ``"e3nn"`` or ``"emlp"``)."""

    in_rep: Any
    out_rep: Any
    source: str


def declare(module: Any, in_rep: Any = None, out_rep: Any = None) -> Any:
    """Declare how group elements act on ``module``'s input and output; returns ``module``.

    ``in_rep`` / ``out_rep`` are declarations (an Action, a representation or its text, an e3nn
    Irreps, an escnn FieldType, an emlp Rep, a tuple or mapping of them). Checks and
    :func:`eqcheck.trace_equivariance` then read them before anything else, so a plain-torch model
    whose stages are declared can be checked with no arguments and blamed layer by layer:

    >>> import torch, eqcheck
    >>> lin = eqcheck.declare(torch.nn.Linear(3, 3, bias=False), "SO(3): vector", "SO(3): vector")
    >>> module_declarations(lin).source
    'declare'

    ``out_rep`` is required; ``in_rep`` may be left out for a submodule whose input is unknown
    (blame then compares its output only). The declaration is an attribute of the module
    (``eqcheck_declaration``), so it survives ``copy.deepcopy`` and ``module.to(dtype)``.
    """
    if out_rep is None:
        raise InvalidArgument(
            f"declare({type(module).__name__}, in_rep, out_rep): out_rep is missing; pass how the output "
            f"transforms (e.g. 'O(3): 1x1o', or eqcheck.Trivial(G) for an invariant output)"
        )
    for side, decl in (("in_rep", in_rep), ("out_rep", out_rep)):
        if decl is not None and not is_composite(decl):
            as_action(decl, f"declare: {side}")  # refuse what cannot be read, now
    try:
        object.__setattr__(module, _ATTR, Declaration(in_rep, out_rep, "declare"))
    except (AttributeError, TypeError) as e:
        raise InvalidArgument(
            f"declare: cannot attach a declaration to {type(module).__name__} ({e}); wrap it in a "
            f"torch.nn.Module, or pass in_action= / out_action= to the check"
        ) from None
    return module


def module_declarations(fn: Any) -> Declaration | None:
    """What ``fn`` declares about its input and output, first found first (the module docstring's
    order), or None when it declares no output."""
    own = getattr(fn, _ATTR, None)
    if isinstance(own, Declaration):
        return own
    if is_escnn_module(fn):
        return Declaration(fn.in_type, fn.out_type, "escnn")
    out = first_declared(fn, ("out_type", "out_rep"))
    if out is not None:
        return Declaration(first_declared(fn, ("in_type", "in_rep")), out, "attributes")
    irreps = module_irreps(fn)
    if irreps is not None:
        return Declaration(irreps[0], irreps[1], "e3nn")
    reps = module_reps(fn)
    if reps is not None:
        return Declaration(reps[0], reps[1], "emlp")
    return None


def declared_submodules(model: Any) -> list[str]:
    """The names of ``model``'s submodules (the model itself excluded) that declare their output:
    the layers :func:`eqcheck.trace_equivariance` can blame."""
    if not isinstance(model, torch.nn.Module):
        return []
    return [n for n, m in walk(model) if n and module_declarations(m) is not None]


def blame_readiness(model: Any) -> str:
    """``"ready"`` when some submodule of ``model`` declares its actions (a trace can blame it),
    ``"undeclared"`` when it has submodules and none does, ``"leaf"`` otherwise (compiled code,
    torch.fx ``GraphModule`` s such as e3nn's kernels, is not a layer)."""
    if not isinstance(model, torch.nn.Module):
        return "leaf"
    layers = [n for n, m in walk(model) if n and not type(m).__module__.startswith("torch.fx")]
    if not layers:
        return "leaf"
    return "ready" if declared_submodules(model) else "undeclared"


def undeclared_message(fn: Any, side: str) -> str:
    """The error for a model whose ``side`` ("in" or "out") action is neither given nor declared."""
    return f"{side}_action is missing: {type(fn).__name__} declares none. To declare it, {HOW_TO_DECLARE}"


def infer_declaration(fn: Any, given: Any, side: str) -> Any:
    """One side's declaration (``side`` ``"in"`` or ``"out"``): ``given``, else what ``fn``
    declares (:func:`module_declarations`); raises naming every way to declare it when missing."""
    if given is not None:
        return given
    found = module_declarations(fn)
    decl = None if found is None else (found.in_rep if side == "in" else found.out_rep)
    if decl is None:
        raise InvalidArgument(undeclared_message(fn, side))
    return decl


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
