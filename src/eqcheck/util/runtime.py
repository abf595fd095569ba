"""Running a model under test without touching it: module walking, safe copies, modes, seeding.

A check must leave the user's module exactly as it found it: every submodule's ``training`` flag
is restored (:func:`module_mode`), a dtype change or a train-mode run happens on a deep copy
(:func:`safe_deepcopy`), and reseeding restores the global RNG state (:func:`seeded`). Layers
whose output depends on randomness or on the rest of the batch are found by
:func:`stochastic_layers` and :func:`batch_statistics_layers`, so a check can refuse to pass on
them silently.

escnn is never imported here: :func:`escnn_nn` returns ``escnn.nn`` only when the user has
imported it already (importing escnn imports pymanopt, whose jax backend sets ``jax_enable_x64``
process-wide: every later jax computation in the process would run in float64).
"""

from __future__ import annotations

import contextlib
import copy
import inspect
import sys
import traceback
from collections.abc import Callable, Iterator
from typing import Any

import torch

from eqcheck.util.trees import unwrap

__all__ = [
    "escnn_nn",
    "is_escnn_module",
    "is_field_type",
    "walk",
    "tensors_of",
    "module_dtype",
    "module_device",
    "safe_deepcopy",
    "caller",
    "takes_parts",
    "module_mode",
    "seeded",
    "batch_statistics_layers",
    "stochastic_layers",
    "exception_text",
    "name_of",
    "fn_name",
    "MODES",
]

#: The modes a module can be checked in: ``"as_is"`` leaves every flag alone.
MODES = ("eval", "train", "as_is")


def escnn_nn() -> Any:
    """``escnn.nn`` if (and only if) the user already imported escnn, else None."""
    return sys.modules.get("escnn.nn")


def is_escnn_module(fn: Any) -> bool:
    """True for an escnn ``EquivariantModule`` (escnn already imported by the user)."""
    enn = escnn_nn()
    return enn is not None and isinstance(fn, enn.EquivariantModule)


def is_field_type(obj: Any) -> bool:
    """True for an escnn ``FieldType`` (escnn already imported by the user)."""
    enn = escnn_nn()
    return enn is not None and isinstance(obj, enn.FieldType)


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


def module_dtype(m: Any) -> torch.dtype | None:
    """The dtype of the first floating parameter or buffer of ``m`` (None for functions)."""
    if isinstance(m, torch.nn.Module):
        for t in tensors_of(m):
            if t.is_floating_point():
                return t.dtype
    return None


def module_device(m: Any) -> torch.device | None:
    """The device of the first parameter or buffer of ``m`` (None for functions)."""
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


def _positional(fn: Any) -> tuple[int, int, bool] | None:
    """``(required, most, star)``: how many positional arguments ``fn`` (a module: its ``forward``)
    requires, accepts at most, and whether it takes ``*args``; None when unknown."""
    target = fn.forward if isinstance(fn, torch.nn.Module) else fn
    try:
        params = list(inspect.signature(target).parameters.values())
    except (TypeError, ValueError):
        return None
    pos = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    required = sum(1 for p in pos if p.default is p.empty)
    return required, len(pos), any(p.kind == p.VAR_POSITIONAL for p in params)


def takes_parts(fn: Any, x: Any) -> bool:
    """True when ``fn`` is to be called as ``fn(*x)``: ``x`` is a tuple of ``k >= 2`` parts and ``fn``
    requires ``k`` positional arguments (an e3nn tensor product's ``forward(x, y)``), or takes
    ``*args`` and requires none (``ReducedTensorProducts``). A function of one argument gets the
    tuple itself (a model of ``(positions, features)``)."""
    return _splats(_positional(fn), x)


def _splats(sig: tuple[int, int, bool] | None, x: Any) -> bool:
    if sig is None or not isinstance(x, (tuple, list)) or len(x) < 2:
        return False
    required, most, star = sig
    return (required == len(x) <= most) or (star and required == 0)


def caller(fn: Any) -> Callable[[Any], Any]:
    """``fn`` as a function of plain tensors: escnn modules get their input wrapped into a
    ``GeometricTensor`` of their ``in_type``; a tuple goes in as several arguments when ``fn``
    takes them (:func:`takes_parts`: ``m(x1, x2)``); outputs are unwrapped
    (:func:`eqcheck.util.trees.unwrap`)."""
    if is_escnn_module(fn):
        enn = escnn_nn()
        in_type = fn.in_type

        def call(x: Any) -> Any:
            if isinstance(x, torch.Tensor):
                x = enn.GeometricTensor(x, in_type)
            return unwrap(fn(x))

        return call

    sig = _positional(fn)

    def plain(x: Any) -> Any:
        return unwrap(fn(*x)) if _splats(sig, x) else unwrap(fn(x))

    return plain


def _kind_of(m: torch.nn.Module, word: str) -> bool:
    return any(word in c.__name__ for c in type(m).__mro__)


def _uses_batch_stats(m: torch.nn.Module) -> bool:
    if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
        # torch's BatchNorm uses batch statistics in train mode, and always without running stats.
        return m.training or not m.track_running_stats
    return m.training and _kind_of(m, "BatchNorm")  # escnn's InnerBatchNorm, IIDBatchNorm, ...


def batch_statistics_layers(fn: Any) -> list[str]:
    """Names of submodules that normalise with batch statistics now (train mode, or torch
    BatchNorm without running statistics)."""
    if not isinstance(fn, torch.nn.Module):
        return []
    return [(n or type(m).__name__) for n, m in walk(fn) if _uses_batch_stats(m)]


def stochastic_layers(fn: Any) -> list[str]:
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


def _set_training(flags: list[tuple[torch.nn.Module, bool]]) -> None:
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
        _set_training(saved)


@contextlib.contextmanager
def seeded(seed: int | None) -> Iterator[None]:
    """Reseed torch's CPU (and CUDA) generators inside the block and restore them afterwards
    (``None``: do nothing)."""
    if seed is None:
        yield
        return
    devices = list(range(torch.cuda.device_count())) if torch.cuda.is_available() else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        yield


def exception_text(e: BaseException) -> str:
    """``"Type: message (at file:line)"`` of the innermost frame: a module's failure, in one line."""
    frames = traceback.extract_tb(e.__traceback__)
    where = f" (at {frames[-1].filename}:{frames[-1].lineno})" if frames else ""
    return f"{type(e).__name__}: {e}{where}"


def name_of(obj: Any) -> str:
    """An object's ``name`` attribute when it has a non-empty one, else its ``repr``."""
    name = getattr(obj, "name", None)
    if isinstance(name, str) and name:
        return name
    return repr(obj)


def fn_name(fn: Any) -> str:
    """A function's ``__name__``, or a module's class name."""
    return getattr(fn, "__name__", None) or type(fn).__name__
