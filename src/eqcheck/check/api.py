"""Measure, assert and format equivariance: :func:`check_equivariance`, :func:`assert_equivariant`,
:func:`format_result`.

A function ``f`` is equivariant when, for every group element ``g``,

.. math::  f(\\rho_\\mathrm{in}(g)\\, x) = \\rho_\\mathrm{out}(g)\\, f(x).

:func:`check_equivariance` measures both sides at many elements and returns a
:class:`~eqcheck.results.checks.CheckResult` (it never raises because of ``f``: a module that raises,
returns NaN/Inf or changes shape gives status ``"error"`` with the reason, and the other elements
are still measured). :func:`assert_equivariant` raises an ``AssertionError`` whose message
(:func:`format_result`) says which element, which output index, how big against which tolerance and
why, and the float64 verdict. Invariance is the trivial output action.

escnn modules need no declaration: their ``in_type`` / ``out_type`` give both actions, tensors are
wrapped into ``GeometricTensor`` for the call and unwrapped after. Other modules may declare
``in_rep`` / ``out_rep`` (docs/EQCHECK_API.md).

This module is the front door; the work is done in rooms below it (docs/EQCHECK_API.md):
:mod:`eqcheck.util.runtime` and :mod:`eqcheck.util.trees` (running a module safely, tensor trees),
:mod:`eqcheck.check.declarations` (which actions), :mod:`eqcheck.check.elements` (which elements),
:mod:`eqcheck.check.measure` (errors per element and field), :mod:`eqcheck.check.settings` (the options),
:mod:`eqcheck.check.run` (the loop), :mod:`eqcheck.check.precision` (float32 vs float64) and
:mod:`eqcheck.check.message` (messages). Their public names used by callers are re-exported here.

>>> import torch
>>> from eqcheck.groups import C
>>> from eqcheck.actions import ImageRotation
>>> rot = ImageRotation(C(4))
>>> r = check_equivariance(lambda x: x ** 2, torch.rand(1, 1, 9, 9), rot, rot)
>>> r.status, len(r.elements)
('passed', 4)
"""

from __future__ import annotations

from typing import Any

from eqcheck.check.declarations import as_action, blame_readiness, declare, infer_actions, infer_declarations, is_declaration
from eqcheck.check.elements import default_elements
from eqcheck.errors import EqcheckError
from eqcheck.check.message import format_result, hint
from eqcheck.check.plan import record
from eqcheck.check.run import run_check
from eqcheck.check.measure import measure_error
from eqcheck.check.precision import compare_precision
from eqcheck.results.checks import CheckResult, Precision
from eqcheck.util.runtime import MODES, module_mode, safe_deepcopy, tensors_of
from eqcheck.check.settings import STOCHASTIC, CheckSettings, Labels

__all__ = [
    "check_equivariance",
    "assert_equivariant",
    "format_result",
    "hint",
    "measure_error",
    "default_elements",
    "infer_actions",
    "infer_declarations",
    "as_action",
    "is_declaration",
    "declare",
    "module_mode",
    "CheckSettings",
    "Labels",
    "MODES",
    "STOCHASTIC",
]


def check_equivariance(
    fn: Any,
    inputs: Any = None,
    in_action: Any = None,
    out_action: Any = None,
    elements: Any = None,
    dtype: Any = None,
    *,
    settings: CheckSettings | None = None,
    **options: Any,
) -> CheckResult:
    """Measure ``f(rho_in(g) x)`` against ``rho_out(g) f(x)`` at many group elements ``g``.

    **Arguments:**

    - ``fn``: a callable of one argument (an ``nn.Module``, an escnn ``EquivariantModule``, a
      function). It receives what ``in_action`` acts on (a tensor, or a tuple for ``Pair``).
    - ``inputs``: ``x``; a tensor ``(B, ...)``, a ``GeometricTensor``, a tuple of tensors, or
      structured data (a dict, named tuple or dataclass; act on it with ``Structured`` or a
      mapping ``{field: action}``). Empty inputs are refused: a check on nothing cannot pass.
    - ``in_action`` / ``out_action``: eqcheck Actions (or an escnn FieldType, an eqcheck
      Representation or an emlp Rep). Default: read from ``fn.in_type``/``out_type`` (escnn) or
      ``fn.in_rep``/``out_rep``. Invariance: ``out_action=Trivial(G)``.
    - ``elements``: group elements (or indices ``0 <= k < N``, for a finite group of order N;
      indices that would wrap are refused). Default: every element of a
      finite group; for SO(2)/SO(3) the special elements (identity, 90-degree rotations) and
      ``n_samples`` Haar samples drawn with ``seed``.
    - ``dtype``: run in this dtype (``torch.float64``, ``"float32"``). A module is deep-copied before
      it is cast (never cast in place: escnn caches kernel bases and shares them between modules). Default: the
      plugin's ``--eqcheck-dtype`` if set, else the inputs' dtype. A module built in float32 and
      run in float64 keeps float32 rounding in its parameters and cached bases (escnn samples its
      kernel bases in float32), so exact elements get the float32 tolerance then (the ``why``
      says so); build the module in float64 for a float64 tolerance.
    - ``settings``: a :class:`~eqcheck.check.settings.CheckSettings` holding the options below; keyword
      options given beside it override its fields. Every option may also be given as a keyword.
    - ``atol``, ``rtol``: tolerance of exact elements; ``approx_atol``, ``approx_rtol``: of
      approximate ones (defaults in :mod:`eqcheck.check.tolerance`: relative to the output's own scale,
      no absolute floor, so the verdict does not depend on units).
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
    - ``labels``: the report labels, a :class:`~eqcheck.check.settings.Labels` (``name``, ``model``: a
      string, never the module; ``stage``); ``name=``, ``model=``, ``stage=`` set them too. ``expected``: the status you expect
      (``"failed"`` for a negative control), kept in the result so a report can tell an intended
      failure from a bug; ``record``: send the result to the active :mod:`eqcheck.results.recorder`
      recorder (the pytest plugin's).

    **Errors.** With ``a = f(g.x)`` and ``b = g.f(x)`` per output entry ``i``: ``abs_max = max|a-b|``,
    ``rel_max = max|a-b| / max|b|`` (the worst entry against the output's scale, not entry by entry,
    which would blow up near zero), ``rel_mean = mean|a-b| / mean|b|``, ``rel_norm = ||a-b|| / ||b||``
    (Frobenius norms), ``eps_units = rel_max / eps(dtype)``, ``worst_index`` the worst entry.
    Structured outputs are measured field by field, each against its own scale (``fields`` of each
    element; :meth:`~eqcheck.results.checks.CheckResult.field_summary`).
    Exact elements pass when ``max|a-b| <= atol + rtol max|b|``; approximate ones when
    ``||a-b|| <= atol sqrt(n) + rtol ||b||``, where by default ``rtol`` is at least 1.5 times the
    actions' own round-trip interpolation error on ``x`` and ``f(x)`` (see :mod:`eqcheck.check.tolerance`).

    Returns a :class:`~eqcheck.results.checks.CheckResult`. Bad arguments (inputs that do not fit
    ``in_action``, unknown options) raise :class:`~eqcheck.errors.InvalidArgument` /
    :class:`~eqcheck.errors.ShapeMismatch` at once; anything ``fn`` does wrong is reported in the
    result instead. An output with no entries, or exactly zero on both sides at every element,
    gives ``"untested"`` (never ``"passed"``).
    """
    if dtype is not None:
        options["dtype"] = dtype
    s = CheckSettings.build(settings, **options)
    result = run_check(fn, inputs, in_action, out_action, elements, s)
    if result.status == "failed":
        result.blame = blame_readiness(fn)
    if s.precision and result.status in ("passed", "failed"):
        result.precision = compare_precision(fn, inputs, in_action, out_action, elements=result.group_elements,
                                             settings=s.replace(seed=result.seed))
    return record(result, s)


def assert_equivariant(
    fn: Any,
    inputs: Any = None,
    in_action: Any = None,
    out_action: Any = None,
    elements: Any = None,
    dtype: Any = None,
    *,
    diagnose: bool = True,
    allow_untested: bool = False,
    settings: CheckSettings | None = None,
    **options: Any,
) -> CheckResult:
    """:func:`check_equivariance` (same arguments) that raises ``AssertionError`` with
    :func:`format_result`'s message unless the status is ``"passed"``. ``"untested"`` raises too
    (an unmade check is not a pass: the identity only, an invariant input, dropout, ...) unless the
    caller opts in with ``allow_untested=True``, which returns the untested result instead (for a
    test that means to record a check it knows cannot be made). With ``diagnose`` (default) a failed
    check also runs the float32-vs-float64 comparison, so the message says rounding or structural.
    Returns the result."""
    __tracebackhide__ = True
    result = check_equivariance(fn, inputs, in_action, out_action, elements, dtype, settings=settings, **options)
    if result.status == "passed" or (allow_untested and result.status == "untested"):
        return result
    if diagnose and result.status == "failed" and result.precision is None:
        s = CheckSettings.build(settings, **options).replace(seed=result.seed)
        try:
            result.precision = compare_precision(fn, inputs, in_action, out_action,
                                                 elements=_failing_elements(result), settings=s)
        except EqcheckError as e:
            result.precision = Precision(None, None, None, "unavailable", reason=str(e))
    raise AssertionError(format_result(result))


def _failing_elements(result: CheckResult) -> list[Any]:
    """The failing elements of ``result`` (at most 4: the verdict needs only the worst ones)."""
    pairs = list(zip(result.group_elements, result.elements))
    failing = sorted((p for p in pairs if p[1].status == "failed"), key=lambda p: -(p[1].ratio or 0))
    return [g for g, _ in failing[:4]] or list(result.group_elements[:4])
