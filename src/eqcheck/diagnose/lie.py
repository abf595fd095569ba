"""The Lie derivative: local equivariance error under continuous SO(2) image rotations.

After Gruver et al. (2023), "The Lie Derivative for Measuring Learned Equivariance":

.. math::

    L f(x) = \\frac{d}{dt}\\Big[\\rho_\\mathrm{out}(-t)\\, f(\\rho_\\mathrm{in}(t)\\, x)\\Big]_{t=0}

where ``rho_in(t)`` rotates the image content counter-clockwise on screen by ``t`` radians (the
convention of docs/CONVENTIONS.md) with **continuous bilinear resampling**
(``torch.nn.functional.grid_sample``, reflection at the borders by default, as in their code), and
``rho_out(-t)`` rotates the output back (spatially for image-like outputs, and by a fibre
representation when the channels are not scalars). ``L f = 0`` for an exactly equivariant ``f``.
We take the central finite difference

.. math::  L f(x) \\approx \\frac{\\rho_\\mathrm{out}(-h) f(\\rho_\\mathrm{in}(h) x) - \\rho_\\mathrm{out}(h) f(\\rho_\\mathrm{in}(-h) x)}{2h}

with ``h = step`` (default 1e-2 rad). Bilinear resampling is piecewise linear in ``t``, so the
central difference is the symmetric one; even the identity map has ``|Lf| = O(h)`` from the
resampling (``rho(-h) rho(h) != 1``), and float32 rounding adds about ``eps |f| / h``: compare
figures at the same step and dtype, or run in float64.

**Which norm.** The paper reports a normalised squared norm, the released code a mean absolute
value. ``norm="mean_abs"`` (default) gives ``mean_i |Lf(x)_i|`` (kind ``"mean |Lf|"``, the released
code's figure); ``norm="sq"`` gives ``||Lf(x)||_2^2 / n``, the squared norm divided by the number
``n`` of output entries (kind ``"||Lf||^2 / n"``). Both are in output units per radian
(``value``, absolute). **Relative.** ``relative = value / scale`` divides by the same norm of the
output itself, ``mean_i |f(x)_i|`` or ``||f(x)||^2 / n``, over the same region: unit-free
(per radian), so models whose outputs differ in magnitude (millimetres against metres, a
normalised head against a raw one) compare; scaling ``f`` by ``c`` leaves it unchanged. It is
None when ``f(x)`` is exactly zero there.

**Where.** At the border of a finite image the rotation flow leaves the grid: the resampled output
there (reflected or zero-padded) does not move as the content does, and ``|Lf|`` of even a blur is
of order one on the border rows. For image-like outputs the norm is therefore taken over the
inscribed disc (pixel centres within ``(S-1)/2`` of the centre, where the flow stays on the grid)
by default, ``region="disc"``; ``region="all"`` takes every pixel (Gruver et al.'s code does).
Invariant and feature outputs have no region.

Output kinds (``out=``): ``"invariant"`` (``rho_out = 1``: logits, pooled features), ``"image"``
(``(B, C, H, W)`` scalar channels, rotated spatially), ``"features"`` (``(..., D)`` acted on by
``fibre(theta)`` only), an escnn ``FieldType`` (spatial rotation and the type's fibre
representation, which must exist at every angle: trivial fields, or fields of an SO(2) gspace).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import torch
import torch.nn.functional as F

from eqcheck.check.plan import entry_settings, prepare, record
from eqcheck.check.settings import CheckSettings
from eqcheck.util.runtime import caller, is_escnn_module, is_field_type, module_mode, walk
from eqcheck.util.trees import unwrap
from eqcheck.errors import InvalidArgument, check_finite_float, check_floating, check_one_of
from eqcheck.results.checks import LieResult

__all__ = ["rotate_continuous", "lie_derivative", "lie_derivative_layers", "NORMS"]

NORMS = {"mean_abs": "mean |Lf|", "sq": "||Lf||^2 / n"}
PADDINGS = ("reflection", "zeros", "border")


def rotate_continuous(x: torch.Tensor, theta: float, padding: str = "reflection") -> torch.Tensor:
    """Rotate images ``(..., C, H, W)`` (``H == W``) counter-clockwise on screen by ``theta`` radians
    about the centre ``((H-1)/2, (W-1)/2)``, by bilinear resampling: ``out(p) = x(R(-theta) p)``
    (``p`` in a y-up frame at the centre), so ``theta = pi/2`` matches ``torch.rot90(x, 1, (-2, -1))``
    up to rounding."""
    check_floating(x, "rotate_continuous input")
    if x.dim() < 3 or x.shape[-1] != x.shape[-2]:
        raise InvalidArgument(
            f"rotate_continuous: expected square images (..., C, H, W) with H == W, got shape {tuple(x.shape)}"
        )
    lead, (c, h, w) = x.shape[:-3], x.shape[-3:]
    flat = x.reshape(-1, c, h, w)
    lin = torch.linspace(-1.0, 1.0, w, dtype=x.dtype, device=x.device)
    v, u = torch.meshgrid(lin, lin, indexing="ij")  # v: row (down), u: column (right)
    cs, sn = math.cos(theta), math.sin(theta)
    # Counter-clockwise on screen (v down): sample at (u cos - v sin, u sin + v cos).
    grid = torch.stack((cs * u - sn * v, sn * u + cs * v), dim=-1)
    grid = grid.unsqueeze(0).expand(flat.shape[0], h, w, 2)
    out = F.grid_sample(flat, grid, mode="bilinear", padding_mode=padding, align_corners=True)
    return out.reshape(*lead, c, h, w)


def _escnn_fibre(field_type: Any) -> tuple[Callable[[float], torch.Tensor] | None, str]:
    """The fibre representation of an escnn FieldType at any angle, or (None, why not)."""
    group = field_type.fibergroup
    reps = field_type.representations
    if all(r.is_trivial() for r in reps):
        n = field_type.size
        return (lambda t: torch.eye(n, dtype=torch.float64)), ""
    if type(group).__name__ == "SO2":
        return (lambda t: torch.as_tensor(field_type.representation(group.element(t)), dtype=torch.float64)), ""
    names = sorted({r.name for r in reps if not r.is_trivial()})
    return None, (
        f"fibre representation(s) {names} of {group.name} act only at multiples of 360/{group.order()} "
        "degrees: there is no continuous-angle action to differentiate"
    )


class _Side:
    """How ``rho(t)`` acts on one side: spatial rotation (or not) and a fibre matrix (or not)."""

    def __init__(self, spatial: bool, fibre: Callable[[float], torch.Tensor] | None, axis: int):
        self.spatial, self.fibre, self.axis = spatial, fibre, axis

    def __call__(self, t: float, y: torch.Tensor, padding: str) -> torch.Tensor:
        if self.spatial:
            y = rotate_continuous(y, t, padding)
        if self.fibre is not None:
            m = self.fibre(t).to(dtype=y.dtype, device=y.device)
            y = torch.movedim(torch.movedim(y, self.axis, -1) @ m.T, -1, self.axis)
        return y


def _side(out: Any, fibre: Any) -> _Side:
    if is_field_type(out):
        fib, why = _escnn_fibre(out)
        if fib is None:
            raise InvalidArgument(f"out={out}: {why}")
        return _Side(True, fib, -3)
    check_one_of(out, ("invariant", "image", "features"), "out")
    if out == "invariant":
        return _Side(False, None, -1)
    if out == "image":
        return _Side(True, fibre, -3)
    if fibre is None:
        raise InvalidArgument("out='features' needs fibre=callable(theta) -> (D, D) matrix acting on the last axis")
    return _Side(False, fibre, -1)


def _value(lf: torch.Tensor, norm: str, disc: bool) -> float:
    lf = lf.detach().to(torch.float64)
    if disc:
        s = lf.shape[-1]
        c = (s - 1) / 2
        ax = torch.arange(s, dtype=torch.float64) - c
        inside = (ax[:, None] ** 2 + ax[None, :] ** 2 <= c**2 + 1e-9).to(lf.device)
        lf = lf[..., inside]
    if norm == "mean_abs":
        return float(lf.abs().mean())
    return float((lf**2).sum() / max(lf.numel(), 1))


REGIONS = ("disc", "all")


def _measured(model: str, layer: str, lf: torch.Tensor, y: Any, norm: str, disc: bool, step: float) -> LieResult:
    """The LieResult of ``lf = Lf(x)``: the absolute ``value`` and, relative to the same norm of the
    output ``y = f(x)`` over the same region, the unit-free ``relative`` (None if ``f(x) = 0``)."""
    value = _value(lf, norm, disc)
    scale = _value(y, norm, disc) if isinstance(y, torch.Tensor) and y.shape == lf.shape else None
    relative = value / scale if scale else None
    return LieResult(model=model, layer=layer, value=value, kind=NORMS[norm], step=step,
                     region="disc" if disc else "all", relative=relative, scale=scale)


def _lie(call: Callable[[Any], Any], x: torch.Tensor, in_side: _Side, out_side: _Side, step: float,
         padding: str) -> torch.Tensor:
    plus = out_side(-step, unwrap(call(in_side(step, x, padding))), padding)
    minus = out_side(step, unwrap(call(in_side(-step, x, padding))), padding)
    return (plus - minus) / (2 * step)


def _prepare(fn: Any, x: Any, settings: CheckSettings) -> tuple[Any, torch.Tensor]:
    """The callable to run and the input, from the one pipeline (:func:`eqcheck.check.plan.prepare`:
    the dtype of the settings, the session or ``x``; a deep copy, never a cast in place)."""
    x = unwrap(x)
    check_floating(x, "lie_derivative input")
    plan = prepare(fn, x, settings, sides=(), what="lie")
    return plan.run, plan.x


def _check_options(step: float, norm: str, padding: str, region: str) -> float:
    step = check_finite_float(step, "step")
    if not 0 < step < 0.5:
        raise InvalidArgument(f"step must be in (0, 0.5) radians, got step={step}")
    check_one_of(norm, tuple(NORMS), "norm")
    check_one_of(padding, PADDINGS, "padding")
    check_one_of(region, REGIONS, "region")
    return step


def lie_derivative(
    fn: Any,
    x: torch.Tensor,
    *,
    out: Any = None,
    fibre: Callable[[float], torch.Tensor] | None = None,
    in_fibre: Callable[[float], torch.Tensor] | None = None,
    step: float = 1e-2,
    norm: str = "mean_abs",
    padding: str = "reflection",
    region: str = "disc",
    layer: str = "(model)",
    settings: CheckSettings | None = None,
    **options: Any,
) -> LieResult:
    """The Lie derivative of ``fn`` at ``x`` (images ``(B, C, H, W)``, scalar channels unless
    ``in_fibre`` is given), reduced by ``norm``; see the module docstring for the definition.

    **Arguments:**

    - ``out``: ``"invariant"``, ``"image"``, ``"features"`` or an escnn FieldType. Default (None):
      an escnn module's ``out_type``, else ``"invariant"``.
    - ``fibre`` / ``in_fibre``: ``theta -> (C, C)`` matrices acting on the channel axis (images)
      or last axis (features), for non-scalar channels.
    - ``step``: the finite-difference step ``h`` in radians; ``norm``: ``"mean_abs"`` or ``"sq"``.
    - ``padding``: grid_sample padding (``"reflection"``, Gruver et al.'s choice; ``"zeros"``).
    - ``region``: ``"disc"`` (default: image outputs are measured on the inscribed disc) or ``"all"``.
    - ``layer``: the layer label of the result.
    - ``settings``: a :class:`~eqcheck.check.settings.CheckSettings` (keyword options beside it
      override its fields). Read here: ``dtype`` (run a deep copy in this dtype; default: the
      plugin's ``--eqcheck-dtype`` if set, else the dtype of ``x``), ``mode`` (restored
      afterwards), ``record`` and the ``model`` label (a string; default the class name of ``fn``).

    Returns a :class:`~eqcheck.results.checks.LieResult` (recorded in the active collector).
    """
    step = _check_options(step, norm, padding, region)
    s = entry_settings(settings, options)
    if out is None:
        out = fn.out_type if is_escnn_module(fn) else "invariant"
    if is_escnn_module(fn):
        fib, why = _escnn_fibre(fn.in_type)
        if fib is None:
            raise InvalidArgument(f"the input type {fn.in_type}: {why}")
        in_side = _Side(True, fib, -3)
    else:
        in_side = _Side(True, in_fibre, -3)
    out_side = _side(out, fibre)
    run, x = _prepare(fn, x, s)
    with module_mode(run, s.mode), torch.no_grad():
        call = caller(run)
        lf = _lie(call, x, in_side, out_side, step, padding)
        y = unwrap(call(x))
    disc = region == "disc" and out_side.spatial
    return record(_measured(s.labels.model or type(fn).__name__, layer, lf, y, norm, disc, step), s)


def _layer_sides(m: torch.nn.Module, inp: Any, outp: Any, assume_scalar: bool) -> tuple[_Side, _Side] | str:
    """The continuous actions on a module's input and output, or the reason there are none."""
    if is_escnn_module(m):
        fi, why_i = _escnn_fibre(m.in_type)
        fo, why_o = _escnn_fibre(m.out_type)
        if fi is None or fo is None:
            return f"input: {why_i}" if fi is None else f"output: {why_o}"
        return _Side(True, fi, -3), _Side(True, fo, -3)
    in_rep, out_rep = getattr(m, "in_rep", None), getattr(m, "out_rep", None)
    if in_rep is not None or out_rep is not None:
        sides = []
        for rep, y in ((in_rep, inp), (out_rep, outp)):
            kind = type(rep).__name__
            if kind == "ImageRotation":
                sides.append(_Side(True, None, -3))
            elif kind == "Trivial":
                sides.append(_Side(False, None, -1))
            elif kind == "FieldTypeAction" and is_field_type(getattr(rep, "field_type", None)):
                fib, why = _escnn_fibre(rep.field_type)
                if fib is None:
                    return why
                sides.append(_Side(True, fib, -3))
            else:
                return f"declared representation {kind} has no continuous-angle image action here"
        return sides[0], sides[1]
    if assume_scalar and isinstance(inp, torch.Tensor) and isinstance(outp, torch.Tensor) \
            and inp.dim() == 4 and outp.dim() == 4 and inp.shape[-1] == inp.shape[-2] \
            and outp.shape[-1] == outp.shape[-2]:
        return _Side(True, None, -3), _Side(True, None, -3)
    return "no declared representation, and not a (B, C, H, W) -> (B, C', H', W') image map"


def lie_derivative_layers(
    module: torch.nn.Module,
    x: torch.Tensor,
    *,
    step: float = 1e-2,
    norm: str = "mean_abs",
    padding: str = "reflection",
    region: str = "disc",
    assume_scalar: bool = True,
    settings: CheckSettings | None = None,
    **options: Any,
) -> list[LieResult]:
    """The Lie derivative of every submodule alone, on the input it receives when ``module`` runs on
    ``x``, in the order the modules finished (the root module last).

    A module's continuous actions come from escnn types (scalar or SO(2) fibres only), declared
    ``in_rep`` / ``out_rep`` (ImageRotation, Trivial, FieldTypeAction) or, with ``assume_scalar``
    (default, Gruver et al.'s convention for ordinary CNNs), from its ``(B, C, H, W)`` tensors read as
    scalar channels. Other modules (e.g. regular fields of C_N, which have no continuous-angle
    action) get status ``"untested"`` with the reason. Arguments as in :func:`lie_derivative`
    (``module`` was called ``model`` in round two; the ``model`` label, or round two's
    ``model_name=``, names it in the results).
    """
    step = _check_options(step, norm, padding, region)
    if not isinstance(module, torch.nn.Module):
        raise InvalidArgument(f"model must be a torch.nn.Module, got {type(module).__name__}")
    s = entry_settings(settings, options)
    run, x = _prepare(module, x, s)
    name = s.labels.model or type(module).__name__
    calls: dict[str, tuple[torch.nn.Module, Any, Any]] = {}
    handles = []
    for n, m in walk(run):
        def hook(mod: torch.nn.Module, args: tuple[Any, ...], output: Any, n: str = n or "(model)") -> None:
            if n not in calls:
                calls[n] = (mod, unwrap(args[0]) if args else None, unwrap(output))
        handles.append(m.register_forward_hook(hook))
    results = []
    with module_mode(run, s.mode), torch.no_grad():
        try:
            caller(run)(x)
        finally:
            for h in handles:
                h.remove()
        for n, (m, inp, outp) in calls.items():
            results.append(record(_layer_result(name, n, m, inp, outp, assume_scalar, step, norm, padding, region), s))
    return results


def _layer_result(name: str, n: str, m: torch.nn.Module, inp: Any, outp: Any, assume_scalar: bool, step: float,
                  norm: str, padding: str, region: str) -> LieResult:
    """One module's Lie derivative on its recorded input, or ``untested`` with the reason."""
    sides = _layer_sides(m, inp, outp, assume_scalar)
    if isinstance(sides, str):
        return LieResult(model=name, layer=n, value=None, kind=NORMS[norm], status="untested", reason=sides,
                         step=step)
    try:
        lf = _lie(caller(m), inp, sides[0], sides[1], step, padding)
        return _measured(name, n, lf, outp, norm, region == "disc" and sides[1].spatial, step)
    except Exception as e:  # noqa: BLE001 - one layer's failure must not stop the others
        return LieResult(model=name, layer=n, value=None, kind=NORMS[norm], status="untested",
                         reason=f"{type(e).__name__}: {e}", step=step)
