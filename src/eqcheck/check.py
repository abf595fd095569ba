"""Measure, assert and format equivariance: :func:`check_equivariance`, :func:`assert_equivariant`,
:func:`format_result`.

A function ``f`` is equivariant when, for every group element ``g``,

.. math::  f(\\rho_\\mathrm{in}(g)\\, x) = \\rho_\\mathrm{out}(g)\\, f(x).

:func:`check_equivariance` measures both sides at many elements and returns a
:class:`~eqcheck.result.CheckResult` (it never raises because of ``f``: a module that raises,
returns NaN/Inf or changes shape gives status ``"error"`` with the reason, and the other elements
are still measured). :func:`assert_equivariant` raises an ``AssertionError`` whose message
(:func:`format_result`) says which element, which output index, how big against which tolerance and
why, and the float64 verdict. Invariance is the trivial output action.

escnn modules need no declaration: their ``in_type`` / ``out_type`` give both actions, tensors are
wrapped into ``GeometricTensor`` for the call and unwrapped after. Other modules may declare
``in_rep`` / ``out_rep`` (docs/EQCHECK_API.md).

>>> import torch
>>> from eqcheck.groups import C
>>> from eqcheck.actions import ImageRotation
>>> rot = ImageRotation(C(4))
>>> r = check_equivariance(lambda x: x ** 2, torch.rand(1, 1, 9, 9), rot, rot)
>>> r.status, len(r.elements)
('passed', 4)
"""

from __future__ import annotations

import contextlib
import copy
import math
import sys
import traceback
from collections.abc import Callable, Iterator
from typing import Any

import torch

from eqcheck import collect
from eqcheck.errors import EqcheckError, InvalidArgument, check_one_of, check_positive_int
from eqcheck.precision import compare_precision
from eqcheck.result import STATUSES, CheckResult, ElementError
from eqcheck.tolerance import dtype_name, machine_epsilon, tolerance_for

__all__ = [
    "check_equivariance",
    "assert_equivariant",
    "format_result",
    "measure_error",
    "default_elements",
    "infer_actions",
    "infer_declarations",
    "as_action",
]

MODES = ("eval", "train", "as_is")
STOCHASTIC = ("untested", "seeded")


# --------------------------------------------------------------------------- escnn and declarations
def _escnn_nn() -> Any:
    """escnn.nn if (and only if) the user already imported escnn: eqcheck never imports it itself
    (importing escnn switches jax to float64 process-wide, ENVIRONMENT.md)."""
    return sys.modules.get("escnn.nn")


def _is_escnn_module(fn: Any) -> bool:
    enn = _escnn_nn()
    return enn is not None and isinstance(fn, enn.EquivariantModule)


def _is_field_type(obj: Any) -> bool:
    enn = _escnn_nn()
    return enn is not None and isinstance(obj, enn.FieldType)


_FIELD_ACTIONS: dict[int, tuple[Any, Any]] = {}
_REP_ACTIONS: dict[tuple[int, tuple[int, ...] | None], tuple[Any, Any]] = {}


def _cached(store: dict, key: Any, decl: Any, build: Callable[[], Any]) -> Any:
    """One action per declaration object (and shape): actions cache their matrices, which escnn and
    emlp build slowly. Keyed by ``id`` (escnn's ``__hash__`` is slow), guarded by identity."""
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
    """True for a bare representation (eqcheck Representation or emlp Rep), whose action's trailing
    shape is read from the data (see :func:`as_action`)."""
    from eqcheck import actions

    return decl is not None and not isinstance(decl, actions.Action) and not _is_field_type(decl)


def as_action(decl: Any, what: str = "representation", like: Any = None) -> Any:
    """An eqcheck Action from a declaration: an Action passes through; an escnn ``FieldType`` gives
    ``FieldTypeAction``; an eqcheck Representation or an emlp ``Rep`` gives ``RepAction`` on the
    flattened trailing axes, their shape read from ``like`` when it is given (e.g. ``954 * V`` on
    vertices ``(B, 954, 3)``)."""
    from eqcheck import actions

    if isinstance(decl, actions.Action):
        return decl
    if _is_field_type(decl):
        return _cached(_FIELD_ACTIONS, id(decl), decl, lambda: actions.FieldTypeAction(decl))
    if decl is not None and (hasattr(decl, "dim") or hasattr(decl, "rho_dense")):
        base = _cached(_REP_ACTIONS, (id(decl), None), decl, lambda: actions.RepAction(decl))
        shape = _trailing_shape(base.dim, like)
        if shape is None:
            return base
        return _cached(_REP_ACTIONS, (id(decl), shape), decl, lambda: actions.RepAction(decl, shape=shape))
    raise InvalidArgument(
        f"{what}: expected an eqcheck Action, an escnn FieldType, an eqcheck Representation or an "
        f"emlp Rep, got {decl!r} of type {type(decl).__name__}"
    )


def infer_declarations(fn: Any, in_action: Any = None, out_action: Any = None) -> tuple[Any, Any]:
    """The input and output declarations: the given ones, else ``fn``'s escnn ``in_type`` /
    ``out_type`` or declared ``in_rep`` / ``out_rep``; raises naming what to add when missing."""
    out = []
    for given, attrs, side in ((in_action, ("in_type", "in_rep"), "in"), (out_action, ("out_type", "out_rep"), "out")):
        if given is None:
            for a in attrs:
                if getattr(fn, a, None) is not None:
                    given = getattr(fn, a)
                    break
        if given is None:
            raise InvalidArgument(
                f"{side}_action is missing: pass {side}_action=... (an eqcheck Action), or give "
                f"{type(fn).__name__} an escnn `{attrs[0]}` or an `{attrs[1]}` attribute"
            )
        out.append(given)
    return out[0], out[1]


def infer_actions(fn: Any, in_action: Any = None, out_action: Any = None) -> tuple[Any, Any]:
    """The input and output actions (:func:`infer_declarations` converted by :func:`as_action`)."""
    a, b = infer_declarations(fn, in_action, out_action)
    return as_action(a, "in_action"), as_action(b, "out_action")


# --------------------------------------------------------------------------- tensors in and out
def _unwrap(y: Any) -> Any:
    """GeometricTensor -> its tensor; tuples/lists elementwise; tensors unchanged."""
    if isinstance(y, torch.Tensor):
        return y
    if isinstance(y, (tuple, list)):
        return type(y)(_unwrap(v) for v in y)
    t = getattr(y, "tensor", None)
    if isinstance(t, torch.Tensor) and hasattr(y, "type"):
        return t
    return y


def _parts(y: Any) -> list[torch.Tensor]:
    """The tensors of an output, flattened in order (a tensor, or nested tuples/lists of them)."""
    y = _unwrap(y)
    if isinstance(y, torch.Tensor):
        return [y]
    if isinstance(y, (tuple, list)):
        return [t for v in y for t in _parts(v)]
    raise EqcheckError(
        f"expected the function to return a tensor, a GeometricTensor or a tuple of them, got "
        f"{type(y).__name__}"
    )


def _cast(x: Any, dtype: torch.dtype | None, device: torch.device | None) -> Any:
    if isinstance(x, torch.Tensor):
        if x.is_floating_point() and dtype is not None:
            x = x.to(dtype)
        return x if device is None else x.to(device)
    if isinstance(x, (tuple, list)):
        return type(x)(_cast(v, dtype, device) for v in x)
    return x


def _first_float_dtype(x: Any) -> torch.dtype | None:
    if isinstance(x, torch.Tensor):
        return x.dtype if x.is_floating_point() else None
    if isinstance(x, (tuple, list)):
        for v in x:
            d = _first_float_dtype(v)
            if d is not None:
                return d
    return None


def walk(module: torch.nn.Module) -> Iterator[tuple[str, torch.nn.Module]]:
    """``module.named_modules()``, deduplicated by identity: torch's own dedups with a set, which
    calls escnn's ``__hash__``/``__eq__`` (comparing kernel bases with allclose: slow)."""
    seen: set[int] = set()
    stack: list[tuple[str, torch.nn.Module]] = [("", module)]
    while stack:
        name, m = stack.pop()
        if id(m) in seen:
            continue
        seen.add(id(m))
        yield name, m
        children = [(f"{name}.{k}" if name else k, c) for k, c in m._modules.items() if c is not None]
        stack.extend(reversed(children))


def tensors_of(module: torch.nn.Module) -> Iterator[torch.Tensor]:
    """Every parameter and buffer of ``module`` and its submodules (without escnn's slow hashing)."""
    for _, m in walk(module):
        for t in list(m._parameters.values()) + list(m._buffers.values()):
            if t is not None:
                yield t


def _module_dtype(m: torch.nn.Module) -> torch.dtype | None:
    for t in tensors_of(m):
        if t.is_floating_point():
            return t.dtype
    return None


def _module_device(m: Any) -> torch.device | None:
    if isinstance(m, torch.nn.Module):
        for t in tensors_of(m):
            return t.device
    return None


def safe_deepcopy(module: torch.nn.Module) -> torch.nn.Module:
    """``copy.deepcopy(module)``, also for modules holding non-leaf tensors (an escnn R2Conv in eval
    mode caches its expanded ``filter``, computed from the parameters with autograd history, which
    ``deepcopy`` refuses): those are copied detached. The original is not touched."""
    memo: dict[int, Any] = {}
    for _, m in walk(module):
        for store in (m._buffers, m.__dict__):
            for v in list(store.values()):
                if isinstance(v, torch.Tensor) and v.grad_fn is not None and id(v) not in memo:
                    memo[id(v)] = v.detach().clone()
    return copy.deepcopy(module, memo)


def _caller(fn: Any) -> Callable[[Any], Any]:
    """``fn`` as a function of plain tensors (wrapping into GeometricTensor for escnn modules)."""
    if _is_escnn_module(fn):
        enn = _escnn_nn()
        in_type = fn.in_type

        def call(x: Any) -> Any:
            if isinstance(x, torch.Tensor):
                x = enn.GeometricTensor(x, in_type)
            return _unwrap(fn(x))

        return call
    return lambda x: _unwrap(fn(x))


# --------------------------------------------------------------------------- module state
def _kind_of(m: torch.nn.Module, word: str) -> bool:
    return any(word in c.__name__ for c in type(m).__mro__)


def _uses_batch_stats(m: torch.nn.Module) -> bool:
    if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
        # torch's BatchNorm uses batch statistics in train mode, and always without running stats.
        return m.training or not m.track_running_stats
    return m.training and _kind_of(m, "BatchNorm")  # escnn's InnerBatchNorm, IIDBatchNorm, ...


def _train_mode_batch_stats(fn: Any) -> list[str]:
    """Names of submodules that normalise with batch statistics now (train mode, or torch
    BatchNorm without running statistics)."""
    if not isinstance(fn, torch.nn.Module):
        return []
    return [(n or type(m).__name__) for n, m in walk(fn) if _uses_batch_stats(m)]


def _train_mode_dropout(fn: Any) -> list[str]:
    """Names of submodules in train mode that drop at random (p > 0)."""
    if not isinstance(fn, torch.nn.Module):
        return []
    return [
        (n or type(m).__name__)
        for n, m in walk(fn)
        if m.training
        and (isinstance(m, torch.nn.modules.dropout._DropoutNd) or _kind_of(m, "Dropout"))
        and float(getattr(m, "p", 1.0)) > 0
    ]


def _set_training(module: torch.nn.Module, flags: list[tuple[torch.nn.Module, bool]]) -> None:
    """Give every module its flag, parents first, calling ``train()`` only where it changes (escnn's
    ``train()`` builds or drops cached filters, so it must be called, not bypassed)."""
    for m, t in flags:
        if m.training != t:
            m.train(t)


@contextlib.contextmanager
def module_mode(fn: Any, mode: str) -> Iterator[None]:
    """Put ``fn`` (if an ``nn.Module``) in ``mode`` (``"eval"``, ``"train"``, ``"as_is"``) for the
    block, and restore every submodule's own flag afterwards, even on exceptions."""
    if not isinstance(fn, torch.nn.Module) or mode == "as_is":
        yield
        return
    saved = [(m, m.training) for _, m in walk(fn)]
    target = mode == "train"
    try:
        if any(m.training != target for m, _ in saved):
            fn.train(target)
        yield
    finally:
        _set_training(fn, saved)


@contextlib.contextmanager
def _seeded(seed: int | None) -> Iterator[None]:
    """Reseed torch's CPU (and CUDA) generators inside the block and restore them afterwards."""
    if seed is None:
        yield
        return
    devices = list(range(torch.cuda.device_count())) if torch.cuda.is_available() else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        yield


# --------------------------------------------------------------------------- elements
def default_elements(group: Any, n_samples: int = 8, seed: int = 0) -> list[Any]:
    """All elements of a finite group; else the group's special elements (identity, 90-degree
    multiples, ...) followed by ``n_samples`` Haar samples drawn with ``seed``."""
    if group.is_finite:
        return list(group.elements())
    gen = torch.Generator().manual_seed(seed)
    out, seen = [], set()
    for g in list(group.special_elements()) + list(group.sample(n_samples, generator=gen)):
        if g not in seen:
            seen.add(g)
            out.append(g)
    return out


def _elements(group: Any, elements: Any, n_samples: int, seed: int) -> list[Any]:
    if elements is None:
        return default_elements(group, n_samples, seed)
    if isinstance(elements, int) and not isinstance(elements, bool):
        elements = [elements]
    if not isinstance(elements, (list, tuple)):
        elements = [elements]
    out = []
    for i, g in enumerate(elements):
        if isinstance(g, int) and not isinstance(g, bool):
            if not group.is_finite:
                raise InvalidArgument(
                    f"elements[{i}]={g}: an integer names an element of a finite group by index, but "
                    f"{group.name} is infinite; pass {group.name}.element(radians=...) instead"
                )
            g = group.element(index=g)
        try:
            out.append(group.coerce(g))
        except EqcheckError as e:
            raise InvalidArgument(f"elements[{i}]: {e}") from None
    if not out:
        raise InvalidArgument("elements is empty: pass None (the default set) or at least one element")
    return out


# --------------------------------------------------------------------------- measuring
def measure_error(a: Any, b: Any, dtype: Any, tolerance: Any) -> dict[str, Any]:
    """Compare ``a = f(g.x)`` with ``b = g.f(x)`` (tensors or tuples of tensors of equal shapes).

    Returns ``abs_max, abs_mean, rel_max, rel_mean, rel_norm, eps_units, ratio, worst_index, passed``
    (definitions in :class:`~eqcheck.result.ElementError`); each part of a tuple is measured against
    its own scale and the figures are the maxima over the parts. The difference is taken in float64.
    Raises :class:`~eqcheck.errors.ShapeMismatch`-like :class:`EqcheckError` when shapes differ.
    """
    pa, pb = _parts(a), _parts(b)
    if len(pa) != len(pb):
        raise EqcheckError(f"the output has {len(pa)} tensors on the transformed input but {len(pb)} on x")
    figs: dict[str, Any] = dict(abs_max=0.0, abs_mean=0.0, rel_max=0.0, rel_mean=0.0, rel_norm=0.0, ratio=0.0)
    worst_index: list[int] | None = None
    worst_ratio = -1.0
    multi = len(pa) > 1
    for i, (ta, tb) in enumerate(zip(pa, pb)):
        if ta.shape != tb.shape:
            raise EqcheckError(
                f"f changed shape: f(g.x){'[' + str(i) + ']' if multi else ''} has shape "
                f"{tuple(ta.shape)} but g.f(x) has shape {tuple(tb.shape)}"
            )
        da, db = ta.detach().to(torch.float64), tb.detach().to(torch.float64)
        d = (da - db).abs()
        n = d.numel()
        if n == 0:
            continue
        abs_max, abs_mean = float(d.max()), float(d.mean())
        scale_max, scale_mean = float(db.abs().max()), float(db.abs().mean())
        norm_d, norm_b = float(torch.linalg.vector_norm(d)), float(torch.linalg.vector_norm(db))

        def ratio_of(num: float, den: float) -> float:
            return 0.0 if num == 0 else (num / den if den > 0 else math.inf)

        rel_max, rel_mean, rel_norm = ratio_of(abs_max, scale_max), ratio_of(abs_mean, scale_mean), ratio_of(norm_d, norm_b)
        err, scale = (abs_max, scale_max) if tolerance.metric == "max" else (norm_d, norm_b)
        r = ratio_of(err, tolerance.bound(scale, n))
        for k, v in (("abs_max", abs_max), ("abs_mean", abs_mean), ("rel_max", rel_max),
                     ("rel_mean", rel_mean), ("rel_norm", rel_norm), ("ratio", r)):
            figs[k] = max(figs[k], v)
        if r > worst_ratio:
            worst_ratio = r
            idx = [int(j) for j in torch.unravel_index(torch.argmax(d), d.shape)]
            worst_index = ([i] if multi else []) + idx
    figs["eps_units"] = figs["rel_max"] / machine_epsilon(dtype)
    figs["worst_index"] = worst_index
    figs["passed"] = figs["ratio"] <= 1.0
    return figs


def _nonfinite(parts: list[torch.Tensor]) -> str:
    bad = []
    for i, t in enumerate(parts):
        if t.is_floating_point() or t.is_complex():
            nan, inf = int(torch.isnan(t).sum()), int(torch.isinf(t).sum())
            if nan or inf:
                bad.append(f"{'output ' + str(i) + ': ' if len(parts) > 1 else ''}{nan} NaN and {inf} Inf of {t.numel()} entries")
    return "; ".join(bad)


def _exception_text(e: BaseException) -> str:
    frames = traceback.extract_tb(e.__traceback__)
    where = f" (at {frames[-1].filename}:{frames[-1].lineno})" if frames else ""
    return f"{type(e).__name__}: {e}{where}"


def _name_of(obj: Any) -> str:
    name = getattr(obj, "name", None)
    if isinstance(name, str) and name:
        return name
    return repr(obj)


def _fn_name(fn: Any) -> str:
    return getattr(fn, "__name__", None) or type(fn).__name__


def _exactness(in_action: Any, out_action: Any, g: Any) -> tuple[bool, str]:
    ein, eout = bool(in_action.is_exact(g)), bool(out_action.is_exact(g))
    if ein and eout:
        return True, f"{g.label} acts exactly on input and output"
    which = [n for n, e in (("input", ein), ("output", eout)) if not e]
    return False, f"{g.label} interpolates on the {' and '.join(which)}"


# --------------------------------------------------------------------------- the check
def check_equivariance(
    fn: Any,
    inputs: Any,
    in_action: Any = None,
    out_action: Any = None,
    elements: Any = None,
    dtype: Any = None,
    *,
    atol: float | None = None,
    rtol: float | None = None,
    approx_atol: float | None = None,
    approx_rtol: float | None = None,
    n_samples: int = 8,
    seed: int | None = None,
    mode: str = "eval",
    orbit_batch: bool | None = None,
    stochastic: str = "untested",
    precision: bool = False,
    name: str | None = None,
    model: str | None = None,
    stage: str | None = None,
    expected: str | None = None,
    record: bool = True,
) -> CheckResult:
    """Measure ``f(rho_in(g) x)`` against ``rho_out(g) f(x)`` at many group elements ``g``.

    **Arguments:**

    - ``fn``: a callable of one argument (an ``nn.Module``, an escnn ``EquivariantModule``, a
      function). It receives what ``in_action`` acts on (a tensor, or a tuple for ``Pair``).
    - ``inputs``: ``x``; a tensor ``(B, ...)``, a ``GeometricTensor`` or a tuple of tensors.
    - ``in_action`` / ``out_action``: eqcheck Actions (or an escnn FieldType, an eqcheck
      Representation or an emlp Rep). Default: read from ``fn.in_type``/``out_type`` (escnn) or
      ``fn.in_rep``/``out_rep``. Invariance: ``out_action=Trivial(G)``.
    - ``elements``: group elements (or indices, for a finite group). Default: every element of a
      finite group; for SO(2)/SO(3) the special elements (identity, 90-degree rotations) and
      ``n_samples`` Haar samples drawn with ``seed``.
    - ``dtype``: run in this dtype (``torch.float64``, ``"float32"``). A module is deep-copied before
      it is cast (never cast in place: escnn's shared basis cache, ENVIRONMENT.md). Default: the
      plugin's ``--eqcheck-dtype`` if set, else the inputs' dtype. A module built in float32 and
      run in float64 keeps float32 rounding in its parameters and cached bases (escnn samples its
      kernel bases in float32), so exact elements get the float32 tolerance then (the ``why``
      says so); build the module in float64 for a float64 tolerance.
    - ``atol``, ``rtol``: tolerance of exact elements; ``approx_atol``, ``approx_rtol``: of
      approximate ones (defaults in :mod:`eqcheck.tolerance`).
    - ``mode``: ``"eval"`` (default), ``"train"`` or ``"as_is"``; every submodule's own mode is
      restored afterwards, even on exceptions.
    - ``orbit_batch``: in train mode with batch-statistics layers (BatchNorm), replace the batch
      by its whole group orbit ``[h.x for h in G]`` so the batch statistics are invariant.
      None (default): do so when it is needed and the group is finite. False, or an infinite group:
      the check is ``"untested"`` with the reason (never passed silently). A train-mode module is
      deep-copied first, so its running statistics are left alone.
    - ``stochastic``: train-mode dropout makes ``f`` random: ``"untested"`` (default) reports so;
      ``"seeded"`` reseeds torch identically before every call (global RNG state restored).
    - ``precision``: also run in float32 and float64 and attach the rounding/structural verdict.
    - ``name``, ``model``, ``stage``: labels for the report; ``expected``: the status you expect
      (``"failed"`` for a negative control), kept in the result so a report can tell an intended
      failure from a bug; ``record``: send the result to the active :mod:`eqcheck.collect`
      recorder (the pytest plugin's).

    **Errors.** With ``a = f(g.x)`` and ``b = g.f(x)`` per output entry ``i``: ``abs_max = max|a-b|``,
    ``rel_max = max|a-b| / max|b|`` (the worst entry against the output's scale, not entry by entry,
    which would blow up near zero), ``rel_mean = mean|a-b| / mean|b|``, ``rel_norm = ||a-b|| / ||b||``
    (Frobenius norms), ``eps_units = rel_max / eps(dtype)``, ``worst_index`` the worst entry.
    Exact elements pass when ``max|a-b| <= atol + rtol max|b|``; approximate ones when
    ``||a-b|| <= atol sqrt(n) + rtol ||b||``, where by default ``rtol`` is at least 1.5 times the
    actions' own round-trip interpolation error on ``x`` and ``f(x)`` (see :mod:`eqcheck.tolerance`).

    Returns a :class:`~eqcheck.result.CheckResult`. Bad arguments (inputs that do not fit
    ``in_action``, unknown options) raise :class:`~eqcheck.errors.InvalidArgument` /
    :class:`~eqcheck.errors.ShapeMismatch` at once; anything ``fn`` does wrong is reported in the
    result instead.
    """
    check_one_of(mode, MODES, "mode")
    check_one_of(stochastic, STOCHASTIC, "stochastic")
    n_samples = check_positive_int(n_samples, "n_samples", minimum=0)
    if orbit_batch not in (None, True, False):
        raise InvalidArgument(f"orbit_batch must be None, True or False, got orbit_batch={orbit_batch!r}")
    in_decl, out_decl = infer_declarations(fn, in_action, out_action)
    in_action = as_action(in_decl, "in_action", like=_unwrap(inputs))
    out_action = as_action(out_decl, "out_action")  # refitted to the output below for bare reps
    group = in_action.group
    seed = collect.get_default("seed") if seed is None else seed
    if dtype is None:
        dtype = collect.get_default("dtype")
    x = _unwrap(inputs)
    x_dtype = _first_float_dtype(x)
    if dtype is None:
        if x_dtype is None:
            raise InvalidArgument(
                "inputs hold no floating-point tensor, so the dtype is unknown; pass dtype=torch.float32"
            )
        tdtype = x_dtype
    else:
        tdtype = getattr(torch, dtype_name(dtype), None)
        if not isinstance(tdtype, torch.dtype) or not tdtype.is_floating_point:
            raise InvalidArgument(f"dtype must be a floating-point torch dtype, got dtype={dtype!r}")
    dname = dtype_name(tdtype)
    els = _elements(group, elements, n_samples, seed)

    base = CheckResult(
        name=name or f"{_fn_name(fn)}: {_name_of(in_action)} -> {_name_of(out_action)}",
        group=group.name, in_action=_name_of(in_action), out_action=_name_of(out_action),
        dtype=dname, status="passed", model=model, stage=stage, mode=mode, seed=seed,
        expected=None if expected is None else check_one_of(expected, STATUSES, "expected"),
    )

    # The module we run: cast (deep copy) when the dtype differs; train mode: deep copy too.
    run = fn
    built_in = None
    if isinstance(fn, torch.nn.Module):
        built_in = _module_dtype(fn)
        needs_cast = built_in not in (None, tdtype)
        if needs_cast or mode == "train":
            try:
                run = safe_deepcopy(fn)
            except Exception as e:  # noqa: BLE001 - say what to do instead
                why = f"to run it in {dname}" if needs_cast else "to run it in train mode without touching it"
                raise EqcheckError(
                    f"cannot deep-copy {type(fn).__name__} {why}: {type(e).__name__}: {e}. Pass a module "
                    f"already in {dname} (and dtype=None), or mode='eval'"
                ) from e
            if needs_cast:
                run = run.to(tdtype)
    device = _module_device(run)
    x = _cast(x, tdtype, device)
    in_action.validate(x)
    x = in_action.mask(x)  # a masked action works on masked data: both sides see the same input

    refit = out_decl if is_declaration(out_decl) else None
    result = _run_check(run, x, in_action, out_action, refit, els, base, mode, orbit_batch, stochastic, seed,
                        dict(atol=atol, rtol=rtol, built_in=built_in),
                        dict(atol=approx_atol, rtol=approx_rtol, built_in=built_in))
    if precision and result.status in ("passed", "failed"):
        result.precision = compare_precision(
            fn, inputs, in_decl, out_decl, elements=els, mode=mode, orbit_batch=orbit_batch,
            stochastic=stochastic, seed=seed,
        )
    if record:
        collect.record(result)
    return result


def _round_trip(action: Any, g: Any, z: Any, gz: Any) -> float:
    """``||g^-1.(g.z) - z|| / ||z||`` (max over tensor parts): the action's own interpolation loss."""
    back = _parts(action(g.inverse(), gz))
    worst = 0.0
    for t, ref in zip(back, _parts(action.mask(z))):
        d, r = t.detach().to(torch.float64), ref.detach().to(torch.float64)
        den = float(torch.linalg.vector_norm(r))
        if den > 0:
            worst = max(worst, float(torch.linalg.vector_norm(d - r)) / den)
    return worst


def _orbit(x: Any, in_action: Any, group: Any) -> Any:
    if not isinstance(x, torch.Tensor):
        return None
    return torch.cat([in_action(h, x) for h in group.elements()], dim=0)


def _run_check(run, x, in_action, out_action, refit, els, res, mode, orbit_batch, stochastic, seed, exact_tol,
               approx_tol):
    group = in_action.group
    with module_mode(run, mode):
        # Stochastic and batch-coupled modules first: never a silent pass.
        dropout = _train_mode_dropout(run)
        reseed = None
        if dropout:
            if stochastic == "untested":
                res.status = "untested"
                res.reason = (
                    f"stochastic: {', '.join(dropout)} drop(s) at random in train mode, so f(g.x) and "
                    "g.f(x) use different masks; check in mode='eval', or pass stochastic='seeded' to "
                    "reseed torch identically before every call"
                )
                return res
            reseed = seed
        batch_stats = _train_mode_batch_stats(run)
        if batch_stats:
            if orbit_batch is False or not group.is_finite or not isinstance(x, torch.Tensor):
                why = ("orbit_batch=False" if orbit_batch is False else
                       f"{group.name} is infinite" if not group.is_finite else "the inputs are not one tensor")
                res.status = "untested"
                res.reason = (
                    f"batch statistics in {', '.join(batch_stats)}: f(g.x) depends on the rest "
                    f"of the batch, so a check on a non-orbit batch proves nothing ({why}). Check in "
                    "mode='eval', or on an orbit batch (orbit_batch=True with a finite group)"
                )
                return res
            x = _orbit(x, in_action, group)
            res.reason = (f"batch statistics in {', '.join(batch_stats)}: checked on an orbit batch of "
                          f"{x.shape[0]} (the inputs under all of {group.name})")
        call = _caller(run)

        def forward(inp: Any) -> Any:
            with torch.no_grad(), _seeded(reseed):
                return call(inp)

        # The reference f(x).
        try:
            y = forward(x)
            y_parts = _parts(y)
        except Exception as e:  # noqa: BLE001 - any failure of fn is a result, not a crash
            res.status, res.reason = "error", f"f(x) raised {_exception_text(e)}"
            return res
        bad = _nonfinite(y_parts)
        if bad:
            res.status, res.reason = "error", f"f(x) is not finite: {bad}"
            return res
        if refit is not None:  # a bare representation: act on the output's trailing axes
            out_action = as_action(refit, "out_action", like=y_parts[0])
            res.out_action = _name_of(out_action)
        try:
            out_action.validate(y)
        except EqcheckError as e:
            res.status = "error"
            res.reason = f"f(x) does not fit out_action {_name_of(out_action)}: {e}"
            return res

        for g in els:
            exact, how = _exactness(in_action, out_action, g)
            e = ElementError(label=g.label, radians=g.radians, exact=exact, status="passed")
            res.elements.append(e)
            res.group_elements.append(g)
            try:
                xg = in_action(g, x)
                b = out_action(g, y)
                floor = None if exact else _round_trip(in_action, g, x, xg) + _round_trip(out_action, g, y, b)
            except Exception as exc:  # noqa: BLE001
                e.tolerance = tolerance_for(res.dtype, exact, how=how, **(exact_tol if exact else approx_tol))
                e.status, e.reason = "error", f"applying the action raised {_exception_text(exc)}"
                continue
            tol = e.tolerance = tolerance_for(res.dtype, exact, how=how, interpolation_floor=floor,
                                              **(exact_tol if exact else approx_tol))
            try:
                a = out_action.mask(forward(xg))
                a_parts = _parts(a)
            except Exception as exc:  # noqa: BLE001
                e.status, e.reason = "error", f"f(g.x) raised {_exception_text(exc)}"
                continue
            bad = _nonfinite(a_parts)
            if bad:
                e.status, e.reason = "error", f"f(g.x) is not finite: {bad}"
                continue
            try:
                figs = measure_error(a_parts, _parts(b), res.dtype, tol)
            except EqcheckError as exc:
                e.status, e.reason = "error", str(exc)
                continue
            passed = figs.pop("passed")
            for k, v in figs.items():
                setattr(e, k, v)
            e.status = "passed" if passed else "failed"
    statuses = {e.status for e in res.elements}
    if "error" in statuses:
        res.status = "error"
        errs = [e for e in res.elements if e.status == "error"]
        res.reason = f"{len(errs)} of {len(res.elements)} elements could not be compared; first: {errs[0].label}: {errs[0].reason}"
    elif "failed" in statuses:
        res.status = "failed"
    else:
        res.status = "passed"
    return res


# --------------------------------------------------------------------------- format and assert
def _fmt(v: float | None) -> str:
    if v is None:
        return "n/a"
    if v == 0:
        return "0"
    return f"{v:.3g}"


def _element_line(e: ElementError) -> str:
    if e.status == "error":
        return f"    {e.label:<24} ERROR  {e.reason}"
    return (
        f"    {e.label:<24} {e.status:<6} rel_max {_fmt(e.rel_max)} ({_fmt(e.eps_units)} eps), "
        f"rel_norm {_fmt(e.rel_norm)}, abs_max {_fmt(e.abs_max)}, {_fmt(e.ratio)}x allowed"
    )


def format_result(result: CheckResult, max_elements: int = 12) -> str:
    """A readable, actionable account of ``result``: the worst element, its output index, its error
    against the tolerance and the reason for that tolerance, exact and approximate elements
    separately, the float64 verdict when computed, and a hint on what to do."""
    lines = [
        f"equivariance check {result.name!r}: {result.status.upper()}",
        f"  identity checked: f(rho_in(g) x) == rho_out(g) f(x); group {result.group}, "
        f"in {result.in_action}, out {result.out_action}, {result.dtype}, mode {result.mode}",
    ]
    if result.reason:
        lines.append(f"  reason: {result.reason}")
    w = result.worst
    if w is not None and w.status != "error" and w.tolerance is not None:
        judged = "rel_max" if w.tolerance.metric == "max" else "rel_norm"
        lines.append(
            f"  worst: {w.label} ({'exact' if w.exact else 'approximate'} element) at output index "
            f"{w.worst_index}: {judged} {_fmt(w.measure)} = {_fmt(w.ratio)}x what the tolerance allows "
            f"(abs_max {_fmt(w.abs_max)}, {_fmt(w.eps_units)} eps)"
        )
        lines.append(f"  tolerance: {w.tolerance.why}")
    for exact in (True, False):
        els = [e for e in result.elements if e.exact == exact]
        if not els:
            continue
        bad = sum(1 for e in els if e.status != "passed")
        lines.append(f"  {'exact' if exact else 'approximate'} elements: {len(els)}, {bad} not passed")
        shown = sorted(els, key=lambda e: -(e.ratio or 0) if e.status != "error" else -math.inf)
        for e in shown[:max_elements]:
            lines.append(_element_line(e))
        if len(els) > max_elements:
            lines.append(f"    ... {len(els) - max_elements} more")
    p = result.precision
    if p is not None:
        lines.append(
            f"  float32 vs float64: {_fmt(p.float32_rel)} vs {_fmt(p.float64_rel)} (ratio {_fmt(p.ratio)}): "
            f"verdict {p.verdict}" + (f" [{p.basis}]" if p.basis else "") + (f"; {p.reason}" if p.reason else "")
        )
    hint = _hint(result)
    if hint:
        lines.append(f"  hint: {hint}")
    return "\n".join(lines)


def _hint(result: CheckResult) -> str:
    if result.status == "passed":
        return ""
    if result.group_elements:
        ident = [e for g, e in zip(result.group_elements, result.elements) if g.is_identity]
    else:  # read back from JSON
        ident = [e for e in result.elements if e.radians == 0.0 and e.exact]
    if any(e.status == "failed" for e in ident):
        return ("it fails even at the identity: f is not deterministic (dropout? batch statistics?) "
                "or an action is not the identity at the identity element")
    ex = result.exact_elements
    ap = result.approximate_elements
    if ex and all(e.passed for e in ex) and any(not e.passed for e in ap):
        return ("only approximate (interpolated) elements fail: this may be the interpolation of the "
                "action, not the model; check the float64 verdict, or set approx_rtol to your "
                "network's known interpolation floor")
    p = result.precision
    if p is not None and p.verdict == "rounding":
        return "the error shrinks in float64: it is rounding; loosen rtol for this dtype"
    if p is not None and p.verdict == "structural":
        return "the error does not shrink in float64: a layer breaks equivariance; run trace_equivariance to find it"
    if result.status == "failed":
        return "run trace_equivariance(model, x, g) to find the first layer that breaks"
    return ""


def assert_equivariant(*args: Any, diagnose: bool = True, **kwargs: Any) -> CheckResult:
    """:func:`check_equivariance` (same arguments) that raises ``AssertionError`` with
    :func:`format_result`'s message unless the status is ``"passed"`` (``"untested"`` raises too:
    an unmade check is not a pass). With ``diagnose`` (default) a failed check also runs the
    float32-vs-float64 comparison, so the message says rounding or structural. Returns the result."""
    __tracebackhide__ = True
    result = check_equivariance(*args, **kwargs)
    if result.status == "passed":
        return result
    if diagnose and result.status == "failed" and result.precision is None:
        names = ("fn", "inputs", "in_action", "out_action", "elements")
        call = dict(zip(names, args))
        call.update({k: v for k, v in kwargs.items() if k in names + ("mode", "orbit_batch", "stochastic", "seed")})
        call["elements"] = _failing_elements(result)
        try:
            result.precision = compare_precision(**call)
        except EqcheckError as e:
            from eqcheck.result import Precision

            result.precision = Precision(None, None, None, "unavailable", reason=str(e))
    raise AssertionError(format_result(result))


def _failing_elements(result: CheckResult) -> list[Any]:
    """The failing elements of ``result`` (at most 4: the verdict needs only the worst ones)."""
    pairs = list(zip(result.group_elements, result.elements))
    failing = sorted((p for p in pairs if p[1].status == "failed"), key=lambda p: -(p[1].ratio or 0))
    return [g for g, _ in failing[:4]] or list(result.group_elements[:4])
