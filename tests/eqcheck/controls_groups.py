"""Negative and positive controls for the reflection, parity, translation, permutation, product
and voxel groups, each buildable in float32 and float64 (``make(dtype)`` returns a Control).

NEGATIVE controls break exactly one symmetry and must fail at an exact element by at least
``min_ratio`` (100) times what the tolerance allows; POSITIVE controls are the field's own
equivariant layers (e3nn, escnn) or layers equivariant by construction, and must pass at exact
elements. e3nn and escnn are imported inside the builders (escnn switches jax to float64).
"""

from __future__ import annotations

import functools
from typing import Any

import torch
from torch import nn

from controls import Control
from eqcheck.actions import (
    ImageReflection,
    NodePermutation,
    Positions,
    ProductAction,
    RepAction,
    Vectors,
)
from eqcheck.groups import O2, O3, SO3, D, DirectProduct, E, S

N_NODES = 5


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _c(name, fn, x, a, b, expect, dtype, **kw) -> Control:
    kwargs = dict(kw.pop("kwargs", {}))
    kwargs["dtype"] = dtype
    return Control(f"{name} [{str(dtype).replace('torch.', '')}]", fn, x, a, b, expect, kwargs=kwargs, **kw)


class TupleCall(nn.Module):
    """``module(*x)`` for a tuple input (a tensor product of two inputs)."""

    def __init__(self, module: nn.Module):
        super().__init__()
        self.module = module

    def forward(self, x: tuple) -> torch.Tensor:
        return self.module(*x)


# ------------------------------------------------------------------------------------- O(3) / e3nn
@functools.lru_cache(maxsize=None)
def _e3nn_layers() -> dict[str, tuple[nn.Module, Any, Any]]:
    from e3nn import nn as enn
    from e3nn import o3

    torch.manual_seed(20)
    lin = o3.Linear("4x0e+2x1o+1x2e", "2x0e+3x1o+2x2e")
    tp = o3.FullyConnectedTensorProduct("2x0e+2x1o", "1x0e+1x1o+1x2e", "3x0e+2x1o+1x2e")
    gate = enn.Gate("4x0e", [torch.relu], "2x0e", [torch.sigmoid], "2x1o")
    return {"o3.Linear": (lin, lin.irreps_in, lin.irreps_out),
            "FullyConnectedTensorProduct": (TupleCall(tp), (tp.irreps_in1, tp.irreps_in2), tp.irreps_out),
            "Gate": (gate, gate.irreps_in, gate.irreps_out)}


def _e3nn_inputs(irreps_in: Any, seed: int) -> Any:
    if type(irreps_in) is tuple:  # two inputs (an e3nn Irreps is itself a tuple subclass)
        return tuple(_e3nn_inputs(i, seed + k) for k, i in enumerate(irreps_in))
    return torch.randn(6, irreps_in.dim, generator=_gen(seed))


def _e3nn_action(irreps_in: Any) -> Any:
    from eqcheck.actions import Pair

    if type(irreps_in) is tuple:
        return Pair(*(RepAction(i) for i in irreps_in))
    return RepAction(irreps_in)


class ParityBreak(nn.Module):
    """Adds the cross product of the input's first two vectors (a pseudo-vector, 1e) to the output's
    first vector slot (declared 1o): right under rotations, wrong under the inversion."""

    def __init__(self, layer: nn.Module, in_vec: int, out_vec: int):
        super().__init__()
        self.layer, self.in_vec, self.out_vec = layer, in_vec, out_vec

    def forward(self, x: Any) -> torch.Tensor:
        y = self.layer(x)
        x0 = x[0] if isinstance(x, tuple) else x
        a, b = x0[..., self.in_vec:self.in_vec + 3], x0[..., self.in_vec + 3:self.in_vec + 6]
        extra = torch.zeros_like(y)
        extra[..., self.out_vec:self.out_vec + 3] = torch.cross(a, b, dim=-1)
        return y + extra


# offsets of the first two 1o vectors of the input and the first 1o of the output
_VEC_OFFSETS = {"o3.Linear": (4, 2), "FullyConnectedTensorProduct": (2, 3), "Gate": (6, 2)}


def e3nn_layer(name: str, dtype: torch.dtype, broken: bool = False) -> Control:
    layer, irreps_in, irreps_out = _e3nn_layers()[name]
    fn = ParityBreak(layer, *_VEC_OFFSETS[name]) if broken else layer
    x = _e3nn_inputs(irreps_in, 21)
    label = f"e3nn {name}" + (" + parity-breaking cross product" if broken else "")
    return _c(label, fn, x, _e3nn_action(irreps_in), RepAction(irreps_out), "failed" if broken else "passed", dtype,
              elements=O3().special_elements() + O3().sample(4, generator=22),
              why="a cross product is a pseudo-vector: it does not flip under the inversion" if broken else "")


class CrossProduct(nn.Module):
    """``a x b`` for vectors ``(B, 2, 3)`` declared as a vector: a pseudo-vector treated as a vector."""

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        return torch.cross(v[..., 0, :], v[..., 1, :], dim=-1)[..., None, :]


def pseudo_vector_as_vector(dtype: torch.dtype) -> Control:
    x = torch.randn(4, 2, 3, generator=_gen(23))
    return _c("cross product declared a vector under O(3)", CrossProduct(), x, Vectors(O3()), Vectors(O3()), "failed",
              dtype, elements=O3().special_elements(), why="(-a) x (-b) = a x b, not -(a x b)")


# ------------------------------------------------------------------------------ E(n): translations
class AbsolutePositionLayer(nn.Module):
    """``p |p|``: rotation-equivariant, but it reads absolute positions (breaks translations)."""

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        return p * p.norm(dim=-1, keepdim=True)


class EGNNUpdate(nn.Module):
    """EGNN-style: ``v_i = sum_j (p_i - p_j) phi(|p_i - p_j|^2)`` with an MLP ``phi``: relative
    vectors and distances only (E(n) x S_n equivariant)."""

    def __init__(self) -> None:
        super().__init__()
        torch.manual_seed(24)
        self.phi = nn.Sequential(nn.Linear(1, 8), nn.Tanh(), nn.Linear(8, 1))

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        rel = p[..., :, None, :] - p[..., None, :, :]
        return (rel * self.phi((rel * rel).sum(-1, keepdim=True))).sum(-2)


def _points(n_dim: int, dtype_seed: int = 25) -> torch.Tensor:
    return torch.randn(3, N_NODES, n_dim, generator=_gen(dtype_seed))


def euclidean(n_dim: int, dtype: torch.dtype, broken: bool) -> Control:
    G = E(n_dim, box=2.0)
    fn = AbsolutePositionLayer() if broken else EGNNUpdate()
    return _c(f"{'absolute-position layer' if broken else 'EGNN update'} under {G.name}", fn, _points(n_dim),
              Positions(G), Vectors(G), "failed" if broken else "passed", dtype,
              elements=G.special_elements() + G.sample(4, generator=26),
              why="translating p changes p|p| by more than a translation" if broken else "")


class E3nnConv(nn.Module):
    """A NequIP-style e3nn convolution on a complete graph: spherical harmonics (0e+1o+2e) of the
    relative positions, a FullyConnectedTensorProduct with a constant node embedding, weighted by
    a smooth function of the distance, summed over neighbours: node features 2x0e+1x1o."""

    def __init__(self) -> None:
        super().__init__()
        from e3nn import o3

        torch.manual_seed(27)
        self.sh = o3.Irreps.spherical_harmonics(2)
        self.tp = o3.FullyConnectedTensorProduct("2x0e", self.sh, "2x0e+1x1o")
        self.node = nn.Parameter(torch.randn(2))
        self.irreps_out = self.tp.irreps_out

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        from e3nn import o3

        rel = p[..., :, None, :] - p[..., None, :, :]
        sh = o3.spherical_harmonics(self.sh, rel, normalize=False)
        w = torch.exp(-(rel * rel).sum(-1, keepdim=True))
        h = self.node.to(p.dtype).expand(*rel.shape[:-1], 2)
        return (self.tp(h, sh) * w).sum(-2)


def e3nn_conv_e3_sn(dtype: torch.dtype, broken: bool = False) -> Control:
    conv = E3nnConv()
    fn = nn.Sequential(conv, PositionalEmbedding(N_NODES, conv.irreps_out.dim)) if broken else conv
    G = DirectProduct(E(3, box=2.0), S(N_NODES))
    rep = f"E(3, box=2): {conv.irreps_out}"
    ain = ProductAction(Positions(G.factors[0]), NodePermutation(S(N_NODES)), group=G)
    aout = ProductAction(RepAction(rep), NodePermutation(S(N_NODES)), group=G)
    name = "e3nn convolution" + (" + positional embedding" if broken else "")
    return _c(f"{name} under E(3) x S5 (positions in, 2x0e+1x1o node features out)", fn, _points(3),
              ain, aout, "failed" if broken else "passed", dtype, elements=G.special_elements() + G.sample(4, generator=28))


# --------------------------------------------------------------------------------- S_n permutations
class PositionalEmbedding(nn.Module):
    """Adds a fixed embedding per node index: breaks permutation equivariance."""

    def __init__(self, n: int, d: int) -> None:
        super().__init__()
        self.emb = nn.Parameter(torch.randn(n, d, generator=_gen(29)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.emb.to(x.dtype)


class DeepSets(nn.Module):
    """``x W + mean_nodes(x) V``: permutation equivariant by construction."""

    def __init__(self, d: int) -> None:
        super().__init__()
        torch.manual_seed(30)
        self.w, self.v = nn.Linear(d, d), nn.Linear(d, d, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.w(x) + self.v(x.mean(-2, keepdim=True))


def permutations(dtype: torch.dtype, broken: bool) -> Control:
    act = NodePermutation(S(N_NODES))
    fn = PositionalEmbedding(N_NODES, 4) if broken else DeepSets(4)
    x = torch.randn(2, N_NODES, 4, generator=_gen(31))
    return _c(f"{'positional embedding' if broken else 'DeepSets layer'} under S5", fn, x, act, act,
              "failed" if broken else "passed", dtype, why="the embedding stays with the index, not the node" if broken else "")


def so3_sn(dtype: torch.dtype, broken: bool) -> Control:
    G = DirectProduct(SO3(), S(N_NODES))
    ain = ProductAction(Positions(SO3()), NodePermutation(S(N_NODES)))
    fn = nn.Sequential(EGNNUpdate(), PositionalEmbedding(N_NODES, 3)) if broken else EGNNUpdate()
    return _c(f"EGNN update{' + positional embedding' if broken else ''} under SO(3) x S5", fn, _points(3),
              ain, ProductAction(Vectors(SO3()), NodePermutation(S(N_NODES))), "failed" if broken else "passed", dtype,
              elements=G.special_elements() + G.sample(4, generator=32))


# ------------------------------------------------------------------------------- D_N, O(2) (escnn)
@functools.lru_cache(maxsize=None)
def _dihedral_stack(N: int) -> nn.Module:
    from escnn import gspaces
    from escnn import nn as enn

    gs = gspaces.flipRot2dOnR2(N)
    tin, treg = enn.FieldType(gs, [gs.trivial_repr]), enn.FieldType(gs, [gs.regular_repr])
    torch.manual_seed(33)
    return enn.SequentialModule(enn.R2Conv(tin, treg, 3, padding=1), enn.ReLU(treg),
                                enn.PointwiseMaxPool(treg, 3, stride=2, padding=1), enn.GroupPooling(treg))


@functools.lru_cache(maxsize=None)
def _rotation_only(pooled: bool = True) -> nn.Module:
    from escnn import gspaces
    from escnn import nn as enn

    gs = gspaces.rot2dOnR2(4)
    tin, treg = enn.FieldType(gs, [gs.trivial_repr]), enn.FieldType(gs, [gs.regular_repr])
    torch.manual_seed(34)
    return enn.SequentialModule(enn.R2Conv(tin, treg, 3, padding=1), enn.GroupPooling(treg))


class Plain(nn.Module):
    """An escnn module called on plain tensors (so that other actions than its own can be declared)."""

    def __init__(self, module: nn.Module):
        super().__init__()
        self.module = module

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        from escnn.nn import GeometricTensor

        return self.module(GeometricTensor(x, self.module.in_type)).tensor


def _image(seed: int, size: int = 9) -> torch.Tensor:
    return torch.rand(2, 1, size, size, generator=_gen(seed))


def dihedral(N: int, dtype: torch.dtype) -> Control:
    net = _dihedral_stack(N)
    return _c(f"escnn flipRot2dOnR2({N}): R2Conv, ReLU, max pool, GroupPooling", net, _image(35), None, None, "passed",
              dtype)


def rotation_only_conv(group: Any, dtype: torch.dtype) -> Control:
    act = ImageReflection(group)
    return _c(f"C4-equivariant conv (rot2dOnR2(4)) checked under {group.name}", Plain(_rotation_only()), _image(36),
              act, act, "failed", dtype, why="its kernels are not mirror-symmetric")


@functools.lru_cache(maxsize=None)
def _o2_conv() -> nn.Module:
    from escnn import gspaces
    from escnn import nn as enn

    gs = gspaces.flipRot2dOnR2(-1, maximum_frequency=2)
    tin = enn.FieldType(gs, [gs.trivial_repr])
    tout = enn.FieldType(gs, [gs.irrep(1, 1), gs.irrep(1, 0), gs.trivial_repr])
    torch.manual_seed(37)
    return enn.R2Conv(tin, tout, 5, padding=2)


def o2_conv(dtype: torch.dtype) -> Control:
    return _c("escnn O(2) R2Conv (flipRot2dOnR2(-1))", _o2_conv(), _image(38), None, None, "passed", dtype,
              elements=O2().special_elements())


# --------------------------------------------------------------------------- voxels (octaOnR3)
@functools.lru_cache(maxsize=None)
def _octa_conv(stride: int) -> nn.Module:
    from escnn import gspaces
    from escnn import nn as enn

    gs = gspaces.octaOnR3()
    tin, tout = enn.FieldType(gs, [gs.trivial_repr]), enn.FieldType(gs, [gs.regular_repr])
    torch.manual_seed(39)
    return enn.R3Conv(tin, tout, 3, padding=1, stride=stride)


def octa_conv(dtype: torch.dtype, broken: bool) -> Control:
    """float64: escnn's ``export()`` of the same conv (a plain Conv3d with escnn's filter): escnn's
    Octahedral elements cannot be deep-copied, which the float64 cast of the check needs."""
    from eqcheck.actions import FieldTypeAction

    size = 8 if broken else 7
    x = torch.rand(1, 1, size, size, size, generator=_gen(40))
    conv = _octa_conv(2 if broken else 1)
    name = f"escnn R3Conv on octaOnR3, {'stride 2 on an even grid (8^3)' if broken else 'odd grid (7^3)'}"
    fn, ain, aout = conv, None, None
    if dtype == torch.float64:
        fn, ain, aout = conv.eval().export(), FieldTypeAction(conv.in_type), FieldTypeAction(conv.out_type)
        name += " (exported)"
    return _c(name, fn, x, ain, aout, "failed" if broken else "passed", dtype,
              why="the subsampled grid is not symmetric about the centre" if broken else "")


@functools.lru_cache(maxsize=None)
def _so3_conv() -> nn.Module:
    from escnn import gspaces
    from escnn import nn as enn

    gs = gspaces.rot3dOnR3(maximum_frequency=1)
    tin, tout = enn.FieldType(gs, [gs.trivial_repr]), enn.FieldType(gs, [gs.irrep(1), gs.trivial_repr])
    torch.manual_seed(41)
    return enn.R3Conv(tin, tout, 5, padding=2)


def _blob(size: int = 11) -> torch.Tensor:
    """A smooth off-centre blob on a cubic grid (band-limited, so that interpolation is mild)."""
    t = torch.linspace(-1, 1, size)
    z, y, x = torch.meshgrid(t, t, t, indexing="ij")
    return torch.exp(-((z - 0.2) ** 2 + (y + 0.1) ** 2 + x ** 2) / 0.1)[None, None]


def so3_voxels(dtype: torch.dtype, broken: bool) -> Control:
    """escnn R3Conv on rot3dOnR3 (quarter turns exact, other rotations interpolated) vs a plain Conv3d."""
    from eqcheck.actions import FieldTypeAction

    conv = _so3_conv()
    ain, aout = FieldTypeAction(conv.in_type), FieldTypeAction(conv.out_type)
    if broken:
        torch.manual_seed(42)
        fn, name = nn.Conv3d(1, 4, 5, padding=2), "plain Conv3d declared as an R3Conv (rot3dOnR3)"
    else:
        fn, name = (conv if dtype == torch.float32 else conv.eval().export()), "escnn R3Conv on rot3dOnR3, 11^3 voxels"
    return _c(name, fn, _blob(), ain, aout, "failed" if broken else "passed", dtype,
              why="its kernels are not rotation-steerable" if broken else "")


def _d(f, *a):
    return functools.partial(f, *a)


# (id, builder(dtype) -> Control, group, slow)
NEGATIVE = [
    ("o3_linear_parity_break", lambda dt: e3nn_layer("o3.Linear", dt, True), "O(3)", False),
    ("o3_tp_parity_break", lambda dt: e3nn_layer("FullyConnectedTensorProduct", dt, True), "O(3)", False),
    ("o3_gate_parity_break", lambda dt: e3nn_layer("Gate", dt, True), "O(3)", False),
    ("o3_pseudo_vector", pseudo_vector_as_vector, "O(3)", False),
    ("e3_absolute_positions", lambda dt: euclidean(3, dt, True), "E(3)", False),
    ("e2_absolute_positions", lambda dt: euclidean(2, dt, True), "E(2)", False),
    ("sn_positional_embedding", lambda dt: permutations(dt, True), "S5", False),
    ("so3xsn_positional_embedding", lambda dt: so3_sn(dt, True), "SO(3) x S5", False),
    ("e3xsn_e3nn_conv_positional_embedding", lambda dt: e3nn_conv_e3_sn(dt, True), "E(3) x S5", False),
    ("d4_rotation_only_conv", lambda dt: rotation_only_conv(D(4), dt), "D4", False),
    ("o2_rotation_only_conv", lambda dt: rotation_only_conv(O2(), dt), "O(2)", False),
    ("octa_r3conv_stride_even_grid", lambda dt: octa_conv(dt, True), "Octahedral", False),
    ("so3_voxels_plain_conv3d", lambda dt: so3_voxels(dt, True), "SO(3) voxels", False),
]
POSITIVE = [
    ("o3_linear", lambda dt: e3nn_layer("o3.Linear", dt), "O(3)", False),
    ("o3_tensor_product", lambda dt: e3nn_layer("FullyConnectedTensorProduct", dt), "O(3)", False),
    ("o3_gate", lambda dt: e3nn_layer("Gate", dt), "O(3)", False),
    ("e3_egnn", lambda dt: euclidean(3, dt, False), "E(3)", False),
    ("e2_egnn", lambda dt: euclidean(2, dt, False), "E(2)", False),
    ("e3xsn_e3nn_conv", e3nn_conv_e3_sn, "E(3) x S5", False),
    ("sn_deepsets", lambda dt: permutations(dt, False), "S5", False),
    ("so3xsn_egnn", lambda dt: so3_sn(dt, False), "SO(3) x S5", False),
    ("d4_escnn_stack", _d(dihedral, 4), "D4", False),
    ("d8_escnn_stack", _d(dihedral, 8), "D8", False),
    ("o2_escnn_conv", o2_conv, "O(2)", False),
    ("octa_r3conv", lambda dt: octa_conv(dt, False), "Octahedral", False),
    ("so3_voxels_r3conv", lambda dt: so3_voxels(dt, False), "SO(3) voxels", False),
]
