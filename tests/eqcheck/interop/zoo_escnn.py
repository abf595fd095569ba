"""A zoo of escnn's module kinds in 2D and 3D, each with broken twins, checked by eqcheck with no
declaration and by escnn's own ``check_equivariance()``, side by side.

Every module is built in float32 (escnn samples its kernel bases in float32; a float64 copy is
``copy.deepcopy(m).to(torch.float64)``, never ``m.to``: ENVIRONMENT.md) and seeded. Its twins
multiply the input, point by point, by a scalar field ``s(p) = 1 + s0(p) / 2`` (``p`` the grid
point, centred, in ``[-1, 1]``): ``m(s x)``. For a ``g`` that leaves ``s`` invariant,
``m(s . g x) = m(g (s x)) = g m(s x)``, so the twin stays equivariant exactly under the symmetries
of ``s``:

* **parity twin** (groups with reflections): ``s0`` invariant under every rotation of the group and
  odd under its reflections: ``uv(u^2 - v^2)`` in 2D (D4), ``xyz(x^2-y^2)(y^2-z^2)(z^2-x^2)`` in 3D
  (the full octahedral group: its rotations are signed permutations of determinant 1);
* **rotation twin**: ``s0`` invariant under the reflection(s), not under rotations: the row
  coordinate ``v`` in 2D (the mirror flips columns, ``x -> -x``), ``z^2`` in 3D (the inversion).

A field invariant under every rotation of SO(3) is radial, hence even: for O(3) the parity twin is
instead, as in the e3nn zoo, the module declared with every output parity flipped (escnn's O(3)
irrep ``(j, l)`` as ``(1 - j, l)``): rotation-equivariant, broken by the inversion.

``compare(entry, kind)`` runs eqcheck's zero-declaration ``check_equivariance(m)`` (all elements of
a finite group, the special and sampled ones of a continuous one; an input drawn on a 17^2 / 9^3
grid) and escnn's own ``m.check_equivariance()`` (its own elements, input and tolerance; its
printing swallowed), then times eqcheck against escnn's own method on the same input and the same
elements: ``m(x).transform(e)`` against ``m(x.transform(e))`` with ``GeometricTensor.transform``
(what ``EquivariantModule.check_equivariance`` does), median of interleaved rounds.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import statistics
import time
from collections.abc import Callable
from typing import Any

import torch

__all__ = ["Entry", "entries", "KINDS", "build", "compare", "twin"]

KINDS = ("correct", "parity twin", "rotation twin")


@dataclasses.dataclass(frozen=True)
class Entry:
    """One zoo module: name, gspace words, how to build it, whether its group has reflections."""

    name: str
    space: str
    make: Callable[[], Any]
    reflections: bool
    note: str = ""


def _bn_warm(m: Any) -> Any:
    """A batch-norm module with running statistics away from their initial (0, 1)."""
    m.train()
    with torch.no_grad():
        for k in range(3):
            g = torch.Generator().manual_seed(k)
            m(m.in_type(2.0 * torch.randn(4, m.in_type.size, *(9,) * m.in_type.gspace.dimensionality, generator=g) + 0.5))
    return m.eval()


@functools.lru_cache(maxsize=None)
def _space(name: str) -> Any:
    """The gspace named ``name``, built once, on first use (the 3D ones take tens of seconds)."""
    from escnn import gspaces

    return {"D4": lambda: gspaces.flipRot2dOnR2(4), "C8": lambda: gspaces.rot2dOnR2(8),
            "SO(2)": lambda: gspaces.rot2dOnR2(-1), "FullOctahedral": gspaces.fullOctaOnR3,
            "SO(3)": lambda: gspaces.rot3dOnR3(maximum_frequency=2),
            "O(3)": lambda: gspaces.flipRot3dOnR3(maximum_frequency=2)}[name]()


def _ft(space: str, *reps: tuple[int, Any]) -> Any:
    """A FieldType of ``space``: ``reps`` are ``(count, rep)``, a rep being "regular", "trivial", or
    the arguments of ``gspace.irrep``."""
    from escnn import nn

    gs = _space(space)
    out = []
    for n, r in reps:
        rep = getattr(gs, f"{r}_repr") if isinstance(r, str) else gs.irrep(*r)
        out += n * [rep]
    return nn.FieldType(gs, out)


def _entries_2d() -> list[Entry]:
    from escnn import nn

    triv = lambda: _ft("D4", (1, "trivial"))  # noqa: E731
    reg = lambda: _ft("D4", (2, "regular"))  # noqa: E731
    irr = lambda: _ft("D4", (2, (1, 1)))  # noqa: E731
    gate_in = lambda: _ft("D4", (2, "trivial"), (2, (1, 1)))  # noqa: E731
    gates = ["gate"] * 2 + ["gated"] * 2
    E = Entry
    return [
        E("R2Conv", "D4", lambda: nn.R2Conv(triv(), reg(), 5, padding=2), True),
        E("R2Conv (irreps)", "D4", lambda: nn.R2Conv(reg(), irr(), 3, padding=1), True),
        E("R2ConvTransposed", "D4", lambda: nn.R2ConvTransposed(reg(), reg(), 3, padding=1), True),
        E("ReLU", "D4", lambda: nn.ReLU(reg()), True),
        E("ELU", "D4", lambda: nn.ELU(reg()), True),
        E("PointwiseNonLinearity", "D4", lambda: nn.PointwiseNonLinearity(reg(), "p_sigmoid"), True),
        E("NormNonLinearity", "D4", lambda: nn.NormNonLinearity(irr()), True),
        E("GatedNonLinearity1", "D4", lambda: nn.GatedNonLinearity1(gate_in(), gates), True),
        E("InnerBatchNorm", "D4", lambda: _bn_warm(nn.InnerBatchNorm(reg())), True, "eval mode, warmed statistics"),
        E("IIDBatchNorm2d", "D4", lambda: _bn_warm(nn.IIDBatchNorm2d(reg())), True, "eval mode, warmed statistics"),
        E("NormBatchNorm", "D4", lambda: _bn_warm(nn.NormBatchNorm(irr())), True, "eval mode, warmed statistics"),
        E("GroupPooling", "D4", lambda: nn.GroupPooling(reg()), True),
        E("NormPool", "D4", lambda: nn.NormPool(irr()), True),
        E("PointwiseMaxPool", "D4", lambda: nn.PointwiseMaxPool2D(reg(), 3, stride=2, padding=1), True),
        E("PointwiseAvgPool", "D4", lambda: nn.PointwiseAvgPool2D(reg(), 3, stride=2, padding=1), True),
        E("PointwiseAvgPoolAntialiased", "D4",
          lambda: nn.PointwiseAvgPoolAntialiased2D(reg(), sigma=0.6, stride=2, padding=2), True),
        E("NormMaxPool", "D4", lambda: nn.NormMaxPool(irr(), 3, stride=2, padding=1), True),
        E("PointwiseAdaptiveAvgPool", "D4", lambda: nn.PointwiseAdaptiveAvgPool2D(reg(), 1), True),
        E("R2Upsampling", "D4", lambda: nn.R2Upsampling(reg(), scale_factor=2), True),
        E("PointwiseDropout", "D4", lambda: nn.PointwiseDropout(reg(), 0.5), True, "eval mode"),
        E("SequentialModule", "D4", lambda: nn.SequentialModule(
            nn.R2Conv(triv(), reg(), 3, padding=1), nn.ReLU(reg()), nn.PointwiseMaxPool2D(reg(), 3, stride=2, padding=1),
            nn.GroupPooling(reg())), True, "R2Conv, ReLU, stride-2 max pool, group pooling"),
        E("R2Conv + ReLU", "C8", lambda: nn.SequentialModule(
            nn.R2Conv(_ft("C8", (1, "trivial")), _ft("C8", (2, "regular")), 5, padding=2),
            nn.ReLU(_ft("C8", (2, "regular")))), False, "45-degree turns interpolate: approximate elements"),
        E("R2Conv (irreps)", "SO(2)", lambda: nn.R2Conv(_ft("SO(2)", (1, "trivial"), (1, (1,))),
                                                        _ft("SO(2)", (1, (0,)), (1, (1,)), (1, (2,))), 5, padding=2),
          False, "continuous: quarter turns exact, sampled angles approximate"),
    ]


def _entries_3d() -> list[Entry]:
    from escnn import nn

    reg = lambda: _ft("FullOctahedral", (1, "regular"))  # noqa: E731
    E = Entry
    return [
        E("R3Conv", "FullOctahedral", lambda: nn.R3Conv(_ft("FullOctahedral", (1, "trivial")), reg(), 3, padding=1), True),
        E("ReLU", "FullOctahedral", lambda: nn.ReLU(reg()), True),
        E("IIDBatchNorm3d", "FullOctahedral", lambda: _bn_warm(nn.IIDBatchNorm3d(reg())), True,
          "eval mode, warmed statistics"),
        E("GroupPooling", "FullOctahedral", lambda: nn.GroupPooling(reg()), True),
        E("PointwiseMaxPool3D", "FullOctahedral", lambda: nn.PointwiseMaxPool3D(reg(), 3, stride=2, padding=1), True),
        E("PointwiseAvgPoolAntialiased3D", "FullOctahedral",
          lambda: nn.PointwiseAvgPoolAntialiased3D(reg(), sigma=0.6, stride=2, padding=2), True),
        E("R3Upsampling", "FullOctahedral", lambda: nn.R3Upsampling(reg(), scale_factor=2), True),
        E("R3Conv (irreps)", "SO(3)", lambda: nn.R3Conv(_ft("SO(3)", (1, "trivial"), (1, (1,))),
                                                        _ft("SO(3)", (1, "trivial"), (1, (1,)), (1, (2,))), 3, padding=1),
          False, "continuous: the 24 cube rotations exact, sampled ones approximate"),
        E("NormNonLinearity", "SO(3)", lambda: nn.NormNonLinearity(_ft("SO(3)", (2, (1,)))), False),
        E("R3Conv (irreps)", "O(3)", lambda: nn.R3Conv(_ft("O(3)", (1, "trivial"), (1, (1, 1))),
                                                       _ft("O(3)", (1, "trivial"), (1, (0, 1)), (1, (1, 1))), 3, padding=1),
          True, "continuous: the 48 cube symmetries exact, sampled ones approximate"),
    ]


_ENTRIES: list[Entry] = []


def entries() -> list[Entry]:
    """The zoo (escnn imported on first use)."""
    if not _ENTRIES:
        _ENTRIES.extend(_entries_2d() + _entries_3d())
    return _ENTRIES


def _field(x: torch.Tensor, kind: str) -> torch.Tensor:
    """``s(p) = 1 + s0(p) / 2`` on the grid of ``x`` (B, C, *grid), broadcast over batch and channels."""
    d = x.dim() - 2
    axes = [torch.linspace(-1.0, 1.0, n, dtype=x.dtype, device=x.device) for n in x.shape[2:]]
    grid = torch.meshgrid(*axes, indexing="ij")
    if d == 2:
        v, u = grid  # rows (y), columns (x): the mirror flips x
        s0 = u * v * (u ** 2 - v ** 2) * 4.0 if kind == "parity twin" else v
    else:
        z, y, w = grid
        s0 = (w * y * z * (w ** 2 - y ** 2) * (y ** 2 - z ** 2) * (z ** 2 - w ** 2) * 40.0
              if kind == "parity twin" else z ** 2)
    return 1.0 + 0.5 * s0


def _flipped(field_type: Any) -> Any:
    """An O(3) FieldType with every irrep's parity flipped: ``(j, l) -> (1 - j, l)``."""
    from escnn import nn

    G = field_type.fibergroup
    reps = []
    for rep in field_type.representations:
        assert len(rep.irreps) == 1, "the O(3) twin flips fields that are irreps"
        (j, l), = [G.irrep(*i).id for i in rep.irreps]
        reps.append(G.irrep(1 - j, l))
    return nn.FieldType(field_type.gspace, reps)


def twin(module: Any, kind: str) -> Any:
    """``module`` with its input multiplied by the scalar field of ``kind`` (module docstring), or
    for O(3)'s parity twin, declared with flipped output parities."""
    from escnn import nn

    flip = kind == "parity twin" and type(module.in_type.fibergroup).__name__ == "O3"

    class Twin(nn.EquivariantModule):
        def __init__(self) -> None:
            super().__init__()
            self.module, self.in_type = module, module.in_type
            self.out_type = _flipped(module.out_type) if flip else module.out_type

        def forward(self, x: Any) -> Any:
            if flip:
                return self.out_type(self.module(x).tensor)
            return self.module(self.in_type(x.tensor * _field(x.tensor, kind)))

        def evaluate_output_shape(self, input_shape: tuple) -> tuple:
            return self.module.evaluate_output_shape(input_shape)

    return Twin().eval()


def build(entry: Entry, kind: str = "correct", seed: int = 0) -> Any:
    """``entry``'s module (or twin), seeded, in eval mode."""
    torch.manual_seed(seed)
    m = entry.make().eval()
    return m if kind == "correct" else twin(m, kind)


def _escnn_verdict(m: Any) -> tuple[str, str, float]:
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            m.check_equivariance()
    except AssertionError as e:
        text = str(e).splitlines()[0][:200] if str(e) else "AssertionError"
        # escnn's own verdict, or an assertion of its check's own code (a 2D test input for a 3D field)
        verdict = "failed" if text.startswith("The error found") else "error"
        return verdict, text if verdict == "failed" else f"AssertionError in escnn's check: {text}", time.perf_counter() - t0
    except Exception as e:  # noqa: BLE001 - the peer's error is a verdict of the table
        return "error", f"{type(e).__name__}: {e}"[:200], time.perf_counter() - t0
    return "passed", "", time.perf_counter() - t0


def _escnn_loop(m: Any, x: Any, els: list[Any], atol: float = 1e-6, rtol: float = 1e-5) -> bool:
    """escnn's own method on the given escnn elements: ``m(x).transform(e)`` vs ``m(x.transform(e))``."""
    ok = True
    with torch.no_grad():
        for e in els:
            out1 = m(x).transform(e).tensor
            out2 = m(x.transform(e)).tensor
            ok = ok and bool(torch.allclose(out1, out2, atol=atol, rtol=rtol))
    return ok


def compare(entry: Entry, kind: str = "correct", rounds: int = 3, timed: bool = True) -> dict[str, Any]:
    """Both verdicts (and, when ``timed``, both median times on the same elements and input)."""
    import eqcheck
    from eqcheck.actions import FieldTypeAction
    from eqcheck.check.draw import draw_input

    m = build(entry, kind)
    row: dict[str, Any] = {"module": entry.name, "space": entry.space, "dtype": "float32", "kind": kind,
                           "note": entry.note}
    t0 = time.perf_counter()
    r = eqcheck.check_equivariance(m, record=False)
    row["eqcheck_default_s"] = time.perf_counter() - t0
    row["eqcheck"], row["eqcheck_reason"] = r.status, r.reason
    row["eqcheck_worst"] = None if r.worst is None else r.worst.label
    row["eqcheck_elements"] = len(r.elements)
    row["exact_failed"] = sum(1 for e in r.exact_elements if e.status != "passed")
    row["escnn"], row["escnn_reason"], row["escnn_own_s"] = _escnn_verdict(m)
    if not timed:
        return row
    act = FieldTypeAction(m.in_type)
    x = draw_input(act, seed=1, dtype=torch.float32)
    gx = m.in_type(x)
    els = r.group_elements
    escnn_els = [act.escnn_element(g) for g in els]
    ours, theirs = [], []
    for k in range(rounds + 1):
        t0 = time.perf_counter()
        eqcheck.check_equivariance(m, x, elements=els, record=False)
        t1 = time.perf_counter()
        _escnn_loop(m, gx, escnn_els)
        t2 = time.perf_counter()
        if k:
            ours.append(t1 - t0)
            theirs.append(t2 - t1)
    row["eqcheck_s"], row["escnn_s"] = statistics.median(ours), statistics.median(theirs)
    return row
