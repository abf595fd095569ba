"""The one pipeline every entry point shares: :func:`prepare` a :class:`Plan`, run it, :func:`conclude`,
:func:`record`.

``check_equivariance``, ``trace_equivariance``, ``lie_derivative(_layers)``, ``check_rendered`` and
``check_refined`` all start here, so the facts below hold for each of them:

* the dtype is ``settings.dtype``, else the session default (the pytest plugin's
  ``--eqcheck-dtype``), else the inputs' own floating dtype;
* a module whose parameters are in another dtype, or that is run in train mode, is deep-copied
  first (never cast in place: escnn's kernel bases are cached and shared between modules);
* inputs with no entries are refused (:class:`~eqcheck.errors.InvalidArgument`): a check on nothing
  cannot pass;
* the inputs are cast to the dtype and moved to the module's device, validated by the input action
  and masked by it (a masked action works on masked data: both sides see the same input);
* no inputs (``None``): they are drawn from the input action, seeded (:mod:`eqcheck.check.draw`),
  in the settings' dtype, else the module's own, else torch's default.

:func:`conclude` gives a check its status from its elements' (the one rule: any error ->
``error``, any failure -> ``failed``, only exact zeros -> ``untested``, else ``passed``), and
:func:`record` sends a result to the active recorder when ``settings.record`` says so.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import torch

from eqcheck.check.declarations import as_action, infer_declaration, is_declaration
from eqcheck.check.draw import draw_input
from eqcheck.check.settings import CheckSettings
from eqcheck.check.tolerance import dtype_name
from eqcheck.errors import EqcheckError, InvalidArgument
from eqcheck.results import recorder as collect
from eqcheck.results.checks import CheckResult
from eqcheck.util.runtime import module_device, module_dtype, safe_deepcopy
from eqcheck.util.trees import cast, first_float_dtype, map_tensors, named_parts, unwrap

__all__ = ["Plan", "prepare", "entry_settings", "resolve_dtype", "conclude", "record", "guarded", "InputChanged",
           "REFUSALS", "DEGENERATE_REASON", "IN_PLACE_REASON"]

#: What each entry point says when its inputs have no entries.
REFUSALS = {
    "check": ("inputs have no entries (an empty batch or zero-size tensors): a check on nothing measures "
              "nothing and cannot pass; pass at least one sample, e.g. x[:1] of a non-empty batch"),
    "trace": ("x has no entries (an empty batch or zero-size tensors): a trace on nothing blames nothing; "
              "pass at least one sample"),
    "lie": ("lie_derivative input has no entries (shape {shape}): the derivative of nothing is no figure; "
            "pass at least one image"),
    "rendered": ("the rendered input has no entries (an empty batch or zero-size tensors): a check on "
                 "nothing measures nothing and cannot pass; render at least one sample"),
}


#: The words of a check whose every judged element left the input unchanged (issue 18).
DEGENERATE_REASON = ("every checked element leaves the input unchanged ({which}): a broken model cannot be told "
                     "from a correct one; pass non-trivial elements or a generic input (eqcheck.strategies)")

#: The words of a model that wrote into its input.
IN_PLACE_REASON = ("the model changed its input in place: eqcheck ran it on a copy, so your tensor is untouched, "
                   "but f(x) and f(g.x) would each see a different x; make the forward pure (clone before "
                   "writing, no in-place ops such as x.add_() or x[...] = on the input)")


class InputChanged(EqcheckError):
    """The callable under test wrote into its input (:func:`guarded` found the copy changed)."""


def _same(a: torch.Tensor, b: torch.Tensor) -> bool:
    """Exact equality of a copy with its source (bitwise by construction; NaN equals NaN)."""
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if torch.equal(a, b):
        return True
    diff = a != b
    if a.is_floating_point() or a.is_complex():
        diff &= ~(torch.isnan(a) & torch.isnan(b))
    return not bool(diff.any())


def guarded(call: Any) -> Any:
    """``call`` run on a copy of its input, so the caller's tensors are never handed to the model;
    raises :class:`InputChanged` when the model changed that copy in place."""

    def run(inp: Any) -> Any:
        mine = map_tensors(lambda t: t.clone(), inp)
        out = call(mine)
        try:
            before, after = named_parts(inp), named_parts(mine)
        except EqcheckError:
            return out
        if any(not _same(a, b) for (_, a), (_, b) in zip(before, after)):
            raise InputChanged(IN_PLACE_REASON)
        return out

    return run


@dataclasses.dataclass
class Plan:
    """A run ready to go: the callable actually run (the module, or a cast / train-mode deep copy),
    the prepared input ``x``, the actions (``in_action`` / ``out_action``: Actions or None where the
    entry point has its own; ``refit``: a bare output declaration to fit to ``f(x)``), the dtype
    (``dtype``, and its name ``dname``), the module's own dtype ``built_in``, the seed and the
    settings."""

    run: Any
    x: Any
    in_action: Any
    out_action: Any
    refit: Any
    in_decl: Any
    out_decl: Any
    dtype: torch.dtype
    dname: str
    built_in: torch.dtype | None
    seed: int | None
    settings: CheckSettings

    def cast(self, inputs: Any) -> Any:
        """Further inputs (e.g. rendered at a rotated pose) made like :attr:`x`: cast to the
        dtype and moved to the module's device."""
        return cast(unwrap(inputs), self.dtype, module_device(self.run))


def entry_settings(settings: CheckSettings | None, options: dict[str, Any]) -> CheckSettings:
    """The :class:`~eqcheck.check.settings.CheckSettings` of an entry point: ``settings`` with the
    keyword ``options`` folded in (they override its fields); round two's ``model_name=`` is the
    ``model`` label, and a module passed as ``model=`` is refused with the fix."""
    options = dict(options)
    if "model_name" in options:
        old = options.pop("model_name")
        if old is not None:
            options["model"] = old
    if isinstance(options.get("model"), torch.nn.Module):
        raise InvalidArgument(
            "model= is the model's label (a string such as 'EMLP'), got a module; pass the module as the "
            "first argument"
        )
    return CheckSettings.build(settings, **options)


def resolve_dtype(settings: CheckSettings, x: Any, fn: Any = None) -> torch.dtype:
    """``settings.dtype``, else the session default (``--eqcheck-dtype``), else ``x``'s dtype; with
    no ``x`` (to be drawn), ``fn``'s own dtype, else torch's default dtype."""
    name = settings.dtype if settings.dtype is not None else collect.get_default("dtype")
    if name is None and x is None:
        return module_dtype(fn) or torch.get_default_dtype()
    if name is None:
        found = first_float_dtype(x)
        if found is None:
            raise InvalidArgument(
                "inputs hold no floating-point tensor, so the dtype is unknown; pass dtype=torch.float32"
            )
        return found
    t = getattr(torch, dtype_name(name), None)
    if not isinstance(t, torch.dtype) or not t.is_floating_point:
        raise InvalidArgument(f"dtype must be a floating-point torch dtype, got dtype={name!r}")
    return t


def _entries(x: Any) -> int | None:
    try:
        return sum(t.numel() for _, t in named_parts(x))
    except EqcheckError:
        return None  # not a tree of tensors (e.g. a custom object): the action validates it


def _runnable(fn: Any, tdtype: torch.dtype, mode: str) -> tuple[Any, torch.dtype | None]:
    """The callable to run (a deep copy when it must be cast or put in train mode) and the
    module's own dtype."""
    if not isinstance(fn, torch.nn.Module):
        return fn, None
    built_in = module_dtype(fn)
    needs_cast = built_in not in (None, tdtype)
    if not (needs_cast or mode == "train"):
        return fn, built_in
    dname = dtype_name(tdtype)
    try:
        run = safe_deepcopy(fn)
    except Exception as e:  # noqa: BLE001 - say what to do instead
        why = f"to run it in {dname}" if needs_cast else "to run it in train mode without touching it"
        raise EqcheckError(
            f"cannot deep-copy {type(fn).__name__} {why}: {type(e).__name__}: {e}. Pass a module "
            f"already in {dname} (and dtype=None), or mode='eval'"
        ) from e
    return (run.to(tdtype) if needs_cast else run), built_in


def prepare(fn: Any, inputs: Any, settings: CheckSettings, *, in_action: Any = None, out_action: Any = None,
            sides: tuple[str, ...] = ("in", "out"), what: str = "check") -> Plan:
    """Validate everything and build the :class:`Plan`; bad arguments raise here, at once.

    ``sides``: the declarations to read from ``fn`` when not given (``("in", "out")`` for a check,
    ``("in",)`` for a trace, ``()`` for entry points that bring their own actions: the Lie
    derivative's continuous rotation, a rendered scene). ``what`` names the entry point in the
    refusal of empty inputs (:data:`REFUSALS`)."""
    in_decl = infer_declaration(fn, in_action, "in") if "in" in sides else in_action
    out_decl = infer_declaration(fn, out_action, "out") if "out" in sides else out_action
    x = unwrap(inputs)
    in_act = None if in_decl is None else as_action(in_decl, "in_action", like=x)
    out_act = None if out_decl is None else as_action(out_decl, "out_action")  # refitted to f(x) when bare
    seed = collect.get_default("seed") if settings.seed is None else settings.seed
    tdtype = resolve_dtype(settings, x, fn)
    if x is None and in_act is not None:  # no input given: drawn from the input action, seeded
        x = draw_input(in_act, seed=0 if seed is None else seed, dtype=tdtype, device=module_device(fn))
    if _entries(x) == 0:
        shape = tuple(x.shape) if isinstance(x, torch.Tensor) else "?"
        raise InvalidArgument(REFUSALS[what].format(shape=shape))
    run, built_in = _runnable(fn, tdtype, settings.mode)
    x = cast(x, tdtype, module_device(run))
    if in_act is not None:
        in_act.validate(x)
        x = in_act.mask(x)
    refit = out_decl if out_decl is not None and is_declaration(out_decl) else None
    return Plan(run, x, in_act, out_act, refit, in_decl, out_decl, tdtype, dtype_name(tdtype), built_in, seed,
                settings)


def conclude(res: CheckResult, zeros: list[bool] | None = None) -> CheckResult:
    """``res.status`` from its elements: any ``error`` -> ``error`` (the reason names the first),
    any ``failed`` -> ``failed`` (a degenerate element that fails fails the check), every element
    exactly zero on both sides (``zeros``) -> ``untested``, no informative element (every judged
    one degenerate: it left the input unchanged; or none judged) -> ``untested`` with the reason,
    else ``passed``. Elements measured but not judged (status ``untested``) count for nothing."""
    statuses = {e.status for e in res.elements}
    if "error" in statuses:
        errs = [e for e in res.elements if e.status == "error"]
        res.status = "error"
        res.reason = (f"{len(errs)} of {len(res.elements)} elements could not be compared; first: "
                      f"{errs[0].label}: {errs[0].reason}")
    elif "failed" in statuses:
        res.status = "failed"
    elif zeros and all(zeros):
        res.status, res.reason = "untested", (
            "f(x) and f(g.x) are exactly zero at every element: every linear action maps 0 to 0, so the "
            "comparison measured nothing; check on inputs that give a non-zero output")
    elif not any(e.informative for e in res.elements):
        res.status, res.reason = "untested", _no_evidence(res)
    else:
        res.status = "passed"
    return res


def _no_evidence(res: CheckResult) -> str:
    judged = [e for e in res.elements if e.status == "passed"]
    if not judged:
        return ("no element was judged (every element measured only): the figures are recorded, but nothing "
                "was compared against a bound, so nothing is proven")
    if res.group_elements:
        identity = all(g.is_identity for g, e in zip(res.group_elements, res.elements) if e.status == "passed")
    else:  # read back from JSON
        identity = all(e.radians == 0.0 and (e.moved or 0.0) == 0.0 for e in judged)
    which = "the identity only" if identity else "an invariant input"
    moved = max((e.moved for e in judged if e.moved is not None), default=0.0)
    return DEGENERATE_REASON.format(which=which) + f" [{len(judged)} element(s), moved at most {moved:.2g} of ||x||]"


def record(result: Any, settings: CheckSettings) -> Any:
    """Send ``result`` to the active recorder when ``settings.record``; returns ``result``."""
    if settings.record:
        collect.record(result)
    return result
