"""A zoo of e3nn's own modules with irreps, each with two broken twins, checked by eqcheck with no
declaration and by e3nn's ``assert_equivariant``, side by side.

Every module is built under ``torch.set_default_dtype(dtype)`` (e3nn builds its constants in the
default dtype) and seeded. Its twins:

* **parity twin**: the same computation declared with every output parity flipped (``1o`` as
  ``1e``, ``0e`` as ``0o``): it still commutes with every rotation, and breaks only the inversion,
  as a cross product declared ``1o`` does;
* **rotation twin**: the first component of every ``l >= 1`` output irrep scaled by 1.5 (on the
  input instead when the output is all scalars). The inversion acts on each irrep by one sign, so
  it still commutes; a rotation mixes the components of an irrep, so it does not.

``compare(entry, dtype, kind)`` runs eqcheck's zero-declaration ``check_equivariance(m)`` (its
default elements, a drawn input) and e3nn's ``assert_equivariant(m)`` (its own random rotation with
and without the inversion, its own drawn input), then times both on the same input and the same
elements: one rotation ``R`` drawn afresh per round, ``R`` and ``-R`` for eqcheck, e3nn's
``rand_matrix`` returning ``R`` (e3nn tests ``R`` and ``-R`` itself), interleaved, median of rounds.

Used by ``test_e3nn_zoo.py`` and ``scripts/zoo_table.py`` (the table of docs/WHICH_ACTIONS.md).
"""

from __future__ import annotations

import contextlib
import dataclasses
import statistics
import time
from collections.abc import Callable
from typing import Any

import torch

__all__ = ["Entry", "ENTRIES", "KINDS", "build", "compare", "default_dtype", "parity_twin", "rotation_twin"]

KINDS = ("correct", "parity twin", "rotation twin")


@contextlib.contextmanager
def default_dtype(dtype: torch.dtype):
    """``torch.set_default_dtype(dtype)`` for the block (e3nn builds its constants in it)."""
    old = torch.get_default_dtype()
    torch.set_default_dtype(dtype)
    try:
        yield
    finally:
        torch.set_default_dtype(old)


@dataclasses.dataclass(frozen=True)
class Entry:
    """One zoo module: its table name and how to build it (called under the checked default dtype)."""

    name: str
    make: Callable[[], torch.nn.Module]
    note: str = ""


def _batchnorm():
    from e3nn import nn

    m = nn.BatchNorm("2x0e + 2x1o + 1x2e")
    m.train()
    with torch.no_grad():  # running statistics away from their initial (0, 1)
        for k in range(4):
            m(3.0 * torch.randn(16, m.irreps.dim, generator=torch.Generator().manual_seed(k)) + 1.0)
    return m.eval()


class Block(torch.nn.Module):
    """The newcomer's model of issue 19: ``o3.Linear -> nn.Gate -> o3.FullyConnectedTensorProduct``."""

    def __init__(self) -> None:
        super().__init__()
        from e3nn import nn, o3

        self.irreps_in = o3.Irreps("4x0e + 2x1o + 1x2e")
        self.gate = nn.Gate("2x0e", [torch.tanh], "2x0e", [torch.sigmoid], "1x1o + 1x2e")
        self.lin = o3.Linear(self.irreps_in, self.gate.irreps_in)
        self.tp = o3.FullyConnectedTensorProduct(self.gate.irreps_out, self.gate.irreps_out, "2x0e + 1x1o + 1x1e")
        self.irreps_out = self.tp.irreps_out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.gate(self.lin(x))
        return self.tp(y, y)


def _entries() -> list[Entry]:
    from e3nn import nn, o3

    return [
        Entry("o3.Linear", lambda: o3.Linear("4x0e + 2x1o + 1x2e", "2x0e + 3x1o + 1x2e")),
        Entry("o3.TensorProduct", lambda: o3.TensorProduct("2x1o", "1x1o", "2x1e", [(0, 0, 0, "uvw", True)])),
        Entry("o3.FullyConnectedTensorProduct",
              lambda: o3.FullyConnectedTensorProduct("2x0e + 2x1o", "1x0e + 1x1o", "2x0e + 2x1o + 1x1e")),
        Entry("o3.FullTensorProduct", lambda: o3.FullTensorProduct("2x1o", "1x0e + 1x1e")),
        Entry("o3.FullTensorProductv2", lambda: o3.FullTensorProductv2("1x0e + 1x1o", "1x1e")),
        Entry("o3.ElementwiseTensorProduct", lambda: o3.ElementwiseTensorProduct("1x0e + 2x1o", "1x0e + 2x1e")),
        Entry("o3.TensorSquare", lambda: o3.TensorSquare("1x0e + 2x1o")),
        Entry("o3.SphericalHarmonics", lambda: o3.SphericalHarmonics([0, 1, 2, 3], True)),
        Entry("o3.Norm", lambda: o3.Norm("1x0e + 2x1o + 1x2e")),
        Entry("o3.ReducedTensorProducts", lambda: o3.ReducedTensorProducts("ij=ji", i="1o")),
        Entry("nn.Gate", lambda: nn.Gate("2x0e", [torch.relu], "2x0e", [torch.sigmoid], "1x1o + 1x2e")),
        Entry("nn.NormActivation", lambda: nn.NormActivation("2x1o + 1x2e", torch.sigmoid)),
        Entry("nn.Activation", lambda: nn.Activation("2x0e + 1x0o + 1x1o", [torch.relu, torch.tanh, None]),
              "the 1x1o passes through (act None): scalars alone admit no rotation twin"),
        Entry("nn.Extract", lambda: nn.Extract("1x0e + 2x1o + 1x2e", ["2x1o", "1x0e + 1x2e"], [(1,), (0, 2)])),
        Entry("nn.ExtractIr", lambda: nn.ExtractIr("1x0e + 2x1o + 1x2e", "1o")),
        Entry("nn.S2Activation", lambda: nn.S2Activation("1x0e + 1x1e + 1x2e", torch.tanh, res=50),
              "res=50; at res=20 its sampling error (5.8e-5 relative) fails both checks in float64"),
        Entry("nn.BatchNorm", _batchnorm, "eval mode, running statistics from 4 training batches"),
        Entry("nn.Identity", lambda: nn.Identity("1x0e + 1x1o", "1x0e + 1x1o")),
        Entry("nn.Dropout", lambda: nn.Dropout("2x1o", 0.5), "eval mode (train mode: untested, stochastic)"),
        Entry("Linear+Gate+TP block", Block, "issue 19's model: o3.Linear -> nn.Gate -> FullyConnectedTensorProduct"),
    ]


ENTRIES: list[Entry] = []


def entries() -> list[Entry]:
    """The zoo (built lazily: e3nn is imported on first use)."""
    if not ENTRIES:
        ENTRIES.extend(_entries())
    return ENTRIES


def _several(v: Any) -> bool:
    """A tuple of Irreps (several inputs or outputs), not an Irreps (itself a tuple)."""
    from eqcheck.interop.e3nn import is_e3nn_irreps

    return isinstance(v, tuple) and not is_e3nn_irreps(v)


def _io(m: Any) -> tuple[Any, Any]:
    from eqcheck.interop.e3nn import module_irreps

    io = module_irreps(m)
    assert io is not None, f"{type(m).__name__} declares no irreps"
    return io


class _Twin(torch.nn.Module):
    """``module`` with its e3nn declaration copied (``irreps_in`` / ``irreps_in1, 2`` and
    ``irreps_out``, or a list of outputs), so both eqcheck and e3nn read it."""

    def __init__(self, module: torch.nn.Module, irreps_out: Any) -> None:
        super().__init__()
        from e3nn import o3

        self.module = module
        ins, _ = _io(module)
        if _several(ins) and len(ins) == 2 and hasattr(module, "irreps_in1") and not hasattr(module, "irreps_in"):
            self.irreps_in1, self.irreps_in2 = (o3.Irreps(i) for i in ins)
        else:
            self.irreps_in = [o3.Irreps(i) for i in ins] if _several(ins) else o3.Irreps(ins)
        self.irreps_out = [o3.Irreps(i) for i in irreps_out] if _several(irreps_out) else o3.Irreps(irreps_out)

    def forward(self, *args: Any) -> Any:
        return self.module(*args)


def _flip(irreps: Any) -> Any:
    from e3nn import o3

    return o3.Irreps([(mul, (ir.l, -ir.p)) for mul, ir in o3.Irreps(irreps)])


def parity_twin(module: torch.nn.Module) -> torch.nn.Module:
    """``module`` declared with every output parity flipped: rotation-equivariant, not under the
    inversion."""
    _, outs = _io(module)
    return _Twin(module, tuple(_flip(o) for o in outs) if _several(outs) else _flip(outs))


def _anisotropy(irreps: Any) -> torch.Tensor | None:
    """A per-component scale: 1.5 on the first component of every ``l >= 1`` irrep, else 1
    (None when all are scalars)."""
    from e3nn import o3

    scale, i = [], 0
    for mul, ir in o3.Irreps(irreps):
        for _ in range(mul):
            block = [1.0] * ir.dim
            if ir.l >= 1:
                block[0] = 1.5
            scale += block
            i += ir.dim
    return torch.tensor(scale) if any(s != 1.0 for s in scale) else None


class _RotationTwin(_Twin):
    def __init__(self, module: torch.nn.Module) -> None:
        ins, outs = _io(module)
        super().__init__(module, outs)
        out_scales = [_anisotropy(o) for o in (outs if _several(outs) else (outs,))]
        self.on_output = any(s is not None for s in out_scales)
        if self.on_output:
            self.scales = out_scales
        else:
            first = ins[0] if _several(ins) else ins
            self.scales = [_anisotropy(first)]
            assert self.scales[0] is not None, f"{type(module).__name__}: no l >= 1 irrep to break rotations on"

    def forward(self, *args: Any) -> Any:
        if not self.on_output:
            s = self.scales[0].to(args[0])
            return self.module(args[0] * s, *args[1:])
        y = self.module(*args)
        parts = list(y) if isinstance(y, (tuple, list)) else [y]
        parts = [p if s is None else p * s.to(p) for p, s in zip(parts, self.scales)]
        return tuple(parts) if isinstance(y, (tuple, list)) else parts[0]


def rotation_twin(module: torch.nn.Module) -> torch.nn.Module:
    """``module`` with an anisotropic scale on its ``l >= 1`` components: parity-equivariant, not
    rotation-equivariant."""
    return _RotationTwin(module)


def build(entry: Entry, dtype: torch.dtype, kind: str = "correct", seed: int = 0) -> torch.nn.Module:
    """``entry``'s module (or twin) built under the default dtype ``dtype``, seeded."""
    with default_dtype(dtype):
        torch.manual_seed(seed)
        m = entry.make()
        if kind == "parity twin":
            m = parity_twin(m)
        elif kind == "rotation twin":
            m = rotation_twin(m)
    return m.eval()


@contextlib.contextmanager
def _e3nn_rotation(R: torch.Tensor):
    """e3nn's ``o3.rand_matrix`` returning ``R`` (so e3nn tests ``R`` and ``-R``)."""
    from e3nn import o3

    old = o3.rand_matrix
    o3.rand_matrix = lambda *a, **k: R.clone().to(dtype=k.get("dtype", R.dtype))
    try:
        yield
    finally:
        o3.rand_matrix = old


def _e3nn_io_kwargs(m: Any) -> dict[str, Any]:
    """``irreps_in`` / ``irreps_out`` for e3nn when it cannot read them itself (``{}`` when it can)."""
    from e3nn import o3
    from e3nn.util._argtools import _get_io_irreps

    try:
        _get_io_irreps(m)
        return {}
    except ValueError:
        ins, outs = _io(m)
        as_list = (lambda v: [o3.Irreps(i) for i in v] if _several(v) else o3.Irreps(v))
        return {"irreps_in": as_list(ins), "irreps_out": as_list(outs)}


def _verdict(fn: Callable[[], Any]) -> tuple[str, str]:
    try:
        fn()
    except AssertionError as e:
        return "failed", str(e).splitlines()[0][:200]
    except Exception as e:  # noqa: BLE001 - the peer's error is a verdict of the table
        return "error", f"{type(e).__name__}: {e}"[:200]
    return "passed", ""


def compare(entry: Entry, dtype: torch.dtype, kind: str = "correct", rounds: int = 5,
            timed: bool = True) -> dict[str, Any]:
    """Both verdicts (and, when ``timed``, both median times on the same elements and input)."""
    import eqcheck
    from e3nn.util.test import assert_equivariant as e3nn_assert

    from eqcheck.check.declarations import as_action, infer_declarations
    from eqcheck.check.draw import draw_input
    from eqcheck.groups import O3

    m = build(entry, dtype, kind)
    kw = _e3nn_io_kwargs(m)
    row: dict[str, Any] = {"module": entry.name, "dtype": str(dtype).replace("torch.", ""), "kind": kind,
                           "e3nn_needs_irreps": bool(kw), "note": entry.note}
    with default_dtype(dtype):
        r = eqcheck.check_equivariance(m, record=False)
        row["eqcheck"], row["eqcheck_reason"] = r.status, r.reason
        row["eqcheck_worst"] = None if r.worst is None else r.worst.label
        row["eqcheck_elements"] = len(r.elements)
        row["e3nn"], row["e3nn_reason"] = _verdict(lambda: e3nn_assert(m, **kw))
        if not timed:
            return row
        x = draw_input(as_action(infer_declarations(m)[0]), seed=1, dtype=dtype)
        args = list(x) if isinstance(x, tuple) else [x]
        ours, theirs = [], []
        for k in range(rounds + 1):
            g = O3().sample(1, generator=torch.Generator().manual_seed(100 + k))[0]
            els = [g, O3().element(quaternion=g.quaternion, parity=-1)]
            t0 = time.perf_counter()
            eqcheck.check_equivariance(m, x, elements=els, record=False)
            t1 = time.perf_counter()
            with _e3nn_rotation(g.matrix):
                _verdict(lambda: e3nn_assert(m, args_in=args, **kw))
            t2 = time.perf_counter()
            if k:  # the first round warms both up
                ours.append(t1 - t0)
                theirs.append(t2 - t1)
    row["eqcheck_s"], row["e3nn_s"] = statistics.median(ours), statistics.median(theirs)
    return row
