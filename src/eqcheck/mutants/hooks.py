r"""Mutants as torch forward hooks, installed process-wide so that models a test builds itself are hit.

A mutant is ``(target, kind)``. The target names a module by class, optionally a submodule path
inside it: ``"Encoder"``, ``"eqhand.stages.encoder.Encoder"``, ``"EqHandModel:stages.decoder"``,
``"Encoder:net.3"``. :func:`install` registers one global forward hook (and pre-hook)
(``torch.nn.modules.module.register_module_forward_hook``); every module call is filtered by the
target, and a matching module whose declarations (:func:`~eqcheck.mutants.declared.read_signature`)
admit the kind gets its output (or input) replaced by the mutated copy:

.. math::  f_\mathrm{mutant}(x) = m(f(x)) \quad \text{(or } f(m(x)) \text{ for input kinds)}.

Deep copies, ``.double()`` copies and modules built after the hook are all hit, because nothing is
attached to the instances. ``stats`` counts the calls mutated and the calls skipped (with why), so
a mutant that never ran is reported as *not reached*, never as killed or survived.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import torch

from eqcheck.mutants.declared import Signature, read_signature
from eqcheck.mutants.kinds import Kind, _NotHere, kind_named, kinds_for

__all__ = ["Mutant", "Target", "parse_target", "mutant_from_id", "mutants_for", "install", "Survey"]


@dataclass(frozen=True)
class Target:
    """``cls`` (bare or dotted class name) and ``path`` (a submodule path inside it, or ``""``)."""

    cls: str
    path: str = ""

    def __str__(self) -> str:
        return f"{self.cls}:{self.path}" if self.path else self.cls

    def matches_class(self, module: torch.nn.Module) -> bool:
        t = type(module)
        return self.cls in (t.__name__, f"{t.__module__}.{t.__qualname__}")


def parse_target(text: str) -> Target:
    """``"Class"`` or ``"Class:sub.path"`` -> :class:`Target`; ``ValueError`` with the format otherwise."""
    if not isinstance(text, str) or not text.strip() or text.count(":") > 1 or "/" in text:
        raise ValueError(
            f"a mutant target is 'Class' or 'Class:submodule.path' (e.g. 'Encoder', 'EqHandModel:stages.decoder'), got {text!r}"
        )
    cls, _, path = text.strip().partition(":")
    if not cls.replace(".", "").replace("_", "").isalnum():
        raise ValueError(f"mutant target class {cls!r} is not a (dotted) Class name (format: Class or Class:submodule.path)")
    return Target(cls, path)


@dataclass(frozen=True)
class Mutant:
    """One mutant: ``kind`` applied at ``target``. ``id`` is ``"<target>/<kind>"``."""

    target: Target
    kind: Kind

    @property
    def id(self) -> str:
        return f"{self.target}/{self.kind.name}"

    def describe(self, sig: Signature) -> dict[str, str]:
        """``{"id", "target", "kind", "side", "what", "breaks", "module"}`` for a module of ``sig``."""
        _, breaks = self.kind.build(sig)
        return dict(id=self.id, target=str(self.target), kind=self.kind.name, side=self.kind.side,
                    what=self.kind.what, breaks=breaks, module=sig.describe())


def mutant_from_id(mutant_id: str) -> Mutant:
    """``"Encoder/fibre-pair-swap"`` -> :class:`Mutant`; ``ValueError`` saying the format otherwise."""
    target, sep, kind = str(mutant_id).rpartition("/")
    if not sep:
        raise ValueError(f"a mutant id is '<target>/<kind>', e.g. 'Encoder/fibre-pair-swap', got {mutant_id!r}")
    return Mutant(parse_target(target), kind_named(kind))


def mutants_for(module: torch.nn.Module, target: Target | str, kinds: list[str] | None = None) -> list[Mutant]:
    """The mutants of ``kinds`` (default: all) that apply to ``module`` (read from its declarations)."""
    t = parse_target(target) if isinstance(target, str) else target
    return [Mutant(t, k) for k in kinds_for(read_signature(module), kinds)]


def _unwrap(y: Any) -> tuple[torch.Tensor | None, Any]:
    """(tensor, rewrap) for a tensor or an escnn GeometricTensor."""
    if isinstance(y, torch.Tensor):
        return y, lambda t: t
    tensor, ftype = getattr(y, "tensor", None), getattr(y, "type", None)
    if isinstance(tensor, torch.Tensor) and ftype is not None:
        coords = getattr(y, "coords", None)
        if coords is None:
            return tensor, lambda t: type(y)(t, ftype)
        return tensor, lambda t: type(y)(t, ftype, coords)
    return None, None


@dataclass
class _Matcher:
    """Which module calls a target means; keeps the stack of enclosing target-class modules."""

    target: Target
    stack: list[torch.nn.Module] = field(default_factory=list)

    def enter(self, module: torch.nn.Module) -> None:
        if self.target.path and self.target.matches_class(module):
            self.stack.append(module)

    def leave(self, module: torch.nn.Module) -> None:
        if self.stack and self.stack[-1] is module:
            self.stack.pop()

    def hit(self, module: torch.nn.Module) -> bool:
        if not self.target.path:
            return self.target.matches_class(module)
        if not self.stack:
            return False
        try:
            return self.stack[-1].get_submodule(self.target.path) is module
        except AttributeError:
            return False


class _Installed:
    """The global hooks of one mutant; ``remove()`` takes them away. ``stats``: mutated / skipped."""

    def __init__(self, mutant: Mutant):
        self.mutant = mutant
        self.matcher = _Matcher(mutant.target)
        self.stats: Counter[str] = Counter()
        self._sigs: dict[int, Signature] = {}
        mm = torch.nn.modules.module
        self.handles = [
            mm.register_module_forward_pre_hook(self._pre),
            mm.register_module_forward_hook(self._post, always_call=True),
        ]

    def remove(self) -> None:
        for h in self.handles:
            h.remove()
        self.handles.clear()

    def _sig(self, module: torch.nn.Module) -> Signature:
        key = id(module)
        if key not in self._sigs:
            self._sigs[key] = read_signature(module)
        return self._sigs[key]

    def _mutate(self, module: torch.nn.Module, value: Any) -> Any:
        sig = self._sig(module)
        if not self.mutant.kind.applies_to(sig):
            self.stats[f"skipped: {sig.describe()} (kind {self.mutant.kind.name} does not apply)"] += 1
            return None
        tensor, rewrap = _unwrap(value)
        if tensor is None:
            self.stats[f"skipped: {sig.where} gave a {type(value).__name__}, not a tensor"] += 1
            return None
        m, _ = self.mutant.kind.build(sig)
        try:
            out = m(tensor)
        except _NotHere as e:
            self.stats[f"skipped: {e}"] += 1
            return None
        self.stats["mutated"] += 1
        return rewrap(out)

    def _pre(self, module: torch.nn.Module, args: tuple[Any, ...]) -> Any:
        hit = self.matcher.hit(module)
        self.matcher.enter(module)
        if hit and self.mutant.kind.side == "input" and args:
            new = self._mutate(module, args[0])
            if new is not None:
                return (new, *args[1:])
        return None

    def _post(self, module: torch.nn.Module, args: tuple[Any, ...], output: Any) -> Any:
        self.matcher.leave(module)
        if self.mutant.kind.side == "output" and self.matcher.hit(module):
            return self._mutate(module, output)
        return None


def install(mutant: Mutant | str) -> _Installed:
    """Mutate every call of the target in this process from now on; returns a handle with
    ``remove()`` and ``stats`` (a Counter: ``"mutated"`` and ``"skipped: why"``)."""
    return _Installed(mutant_from_id(mutant) if isinstance(mutant, str) else mutant)


class Survey:
    """Global hooks that record, for each target, the mutants that apply to the modules it matches
    (read from the live modules the tests build). ``found``: target -> {mutant id: description}."""

    def __init__(self, targets: list[Target], kinds: list[str] | None = None):
        self.targets, self.kinds = targets, kinds
        self.found: dict[str, dict[str, dict[str, str]]] = {str(t): {} for t in targets}
        self.modules: dict[str, set[str]] = {str(t): set() for t in targets}
        self._matchers = [_Matcher(t) for t in targets]
        self._seen: set[tuple[int, str]] = set()
        mm = torch.nn.modules.module
        self.handles = [
            mm.register_module_forward_pre_hook(self._pre),
            mm.register_module_forward_hook(self._post, always_call=True),
        ]

    def _pre(self, module: torch.nn.Module, args: tuple[Any, ...]) -> None:
        for m in self._matchers:
            if m.hit(module):
                self._record(m.target, module)
            m.enter(module)

    def _post(self, module: torch.nn.Module, args: tuple[Any, ...], output: Any) -> None:
        for m in self._matchers:
            m.leave(module)

    def _record(self, target: Target, module: torch.nn.Module) -> None:
        key = (id(module), str(target))
        if key in self._seen:
            return
        self._seen.add(key)
        sig = read_signature(module)
        self.modules[str(target)].add(sig.describe())
        for mutant in mutants_for(module, target, self.kinds):
            self.found[str(target)].setdefault(mutant.id, mutant.describe(sig))

    def remove(self) -> None:
        for h in self.handles:
            h.remove()
        self.handles.clear()
