"""Negative and positive controls for eqcheck: a check that cannot fail is a defect.

Each control is a function returning a :class:`Control`: the module, its inputs, the two actions,
the elements to check and the status a correct checker must give:

* NEGATIVE controls are deliberately broken; the check must fail at an exact element with the
  error far above tolerance (``min_ratio``: at least 100 times what the tolerance allows), or be
  ``"untested"`` where no check can be made (train-mode BatchNorm on a non-orbit batch, dropout).
* POSITIVE controls are known to be equivariant (escnn's own layers, emlp's equivariant bases);
  the check must pass at exact elements.

The controls of the reflection, parity, translation, permutation, product and voxel groups
(float32 and float64 each) are in ``controls_groups.py``.

escnn and emlp are imported inside the builders: importing escnn switches jax to float64
process-wide (ENVIRONMENT.md), so nothing happens at import time.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn

from eqcheck.actions import ImageRotation, PointsRotation, RepAction
from eqcheck.groups import SO2, SO3, C
from eqcheck.representations import irrep, regular


@dataclasses.dataclass
class Control:
    name: str
    fn: Any
    inputs: Any
    in_action: Any
    out_action: Any
    expect: str  # "failed", "passed", "untested"
    elements: Any = None
    kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    min_ratio: float = 100.0  # negative controls: worst exact element at least this far beyond
    why: str = ""


def _gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _image(b: int, c: int, s: int, seed: int = 0, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    return torch.rand(b, c, s, s, generator=_gen(seed), dtype=dtype)


# ----------------------------------------------------------------------------------- negative
def unconstrained_conv() -> Control:
    """A plain Conv2d with a random (not rotation-symmetric) kernel on scalar images."""
    torch.manual_seed(1)
    conv = nn.Conv2d(2, 3, 3, padding=1)
    return Control("unconstrained conv", conv, _image(2, 2, 17), ImageRotation(C(4)), ImageRotation(C(4)),
                   "failed", why="the kernel is not rotation-symmetric")


class ComponentwiseReLU(nn.Module):
    """ReLU applied to each (x, y) component of vectors ``(B, n, 2)``: not a function of the norm."""

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        return torch.relu(v)


def _vectors(n: int = 4) -> tuple[RepAction, torch.Tensor]:
    act = RepAction(n * irrep(SO2(), 1), shape=(n, 2))
    return act, torch.randn(3, n, 2, generator=_gen(2))


def componentwise_nonlinearity() -> Control:
    act, x = _vectors()
    return Control("pointwise ReLU per vector component", ComponentwiseReLU(), x, act, act, "failed",
                   why="relu(R v) != R relu(v)")


class VectorBias(nn.Module):
    """Adds a fixed vector to every vector of ``(B, n, 2)``: a bias on a vector field."""

    def __init__(self) -> None:
        super().__init__()
        self.bias = nn.Parameter(torch.tensor([0.5, -0.25]))

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        return v + self.bias


def vector_bias() -> Control:
    act, x = _vectors()
    return Control("bias added to a vector field", VectorBias(), x, act, act, "failed",
                   why="R(v + b) != R v + b unless b = 0")


@functools.lru_cache(maxsize=None)
def _c8_types(fields: int = 2) -> tuple[Any, Any, Any]:
    from escnn import gspaces
    from escnn import nn as enn

    gs = gspaces.rot2dOnR2(8)
    return gs, enn.FieldType(gs, [gs.trivial_repr]), enn.FieldType(gs, fields * [gs.regular_repr])


def _strided(size: int) -> tuple[Any, torch.Tensor]:
    from escnn import nn as enn

    _, tin, treg = _c8_types()
    torch.manual_seed(3)
    conv = enn.R2Conv(tin, treg, 3, padding=1, stride=2)
    return conv, _image(2, 1, size, seed=3)


def stride2_even_grid() -> Control:
    """escnn's own R2Conv with stride 2 on a 16x16 grid: the rotation centre (7.5, 7.5) is not on
    the subsampled grid {0, 2, ..., 14}, so even 90-degree rotations break (ENVIRONMENT.md)."""
    conv, x = _strided(16)
    return Control("stride-2 R2Conv on an even grid (16x16)", conv, x, None, None, "failed",
                   elements=[0, 2, 4, 6], why="the subsampled grid is not symmetric about the centre")


class CoordConcat(nn.Module):
    """Concatenates the pixel coordinates (u, v) as two extra channels (CoordConv)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, _, h, w = x.shape
        lin = torch.linspace(-1, 1, w, dtype=x.dtype)
        v, u = torch.meshgrid(lin, lin, indexing="ij")
        coords = torch.stack((u, v))[None].expand(b, 2, h, w)
        return torch.cat((x, coords), dim=1)


def coordinate_concat() -> Control:
    rot = ImageRotation(C(4))
    return Control("layer concatenating pixel coordinates", CoordConcat(), _image(2, 1, 9), rot, rot, "failed",
                   why="the coordinate channels do not rotate with the content")


class AddFixedVector3D(nn.Module):
    """Adds a fixed 3D vector to every point ``(B, n, 3)``: moves the rotation axis off the origin
    (the authors' mesh normalisation ``(x + 16.87) / 67.14 - 0.5`` does this)."""

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        return p + torch.tensor([16.87, 16.87, 16.87], dtype=p.dtype)


def add_fixed_vector_3d() -> Control:
    act = PointsRotation(SO3())
    x = torch.randn(2, 10, 3, generator=_gen(4), dtype=torch.float64)
    return Control("3D layer adding a fixed vector", AddFixedVector3D(), x, act, act, "failed",
                   why="R(p + t) != R p + t")


class GroupBlindPermutation(nn.Module):
    """Reverses the channels of a regular C8 feature vector ``(B, 8)``, ignoring the group: it turns
    the cyclic shift into its inverse."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.flip(-1)


def group_blind_permutation() -> Control:
    act = RepAction(regular(C(8)))
    x = torch.randn(3, 8, generator=_gen(5))
    return Control("permutation ignoring the group", GroupBlindPermutation(), x, act, act, "failed",
                   why="flip . shift = shift^-1 . flip")


def train_batchnorm_non_orbit() -> Control:
    """Train-mode BatchNorm: f(g.x) depends on the other samples of the batch; on a batch that is
    not a group orbit nothing can be concluded: the check must say untested, not passed."""
    bn = nn.BatchNorm2d(2)
    rot = ImageRotation(C(4))
    return Control("train-mode BatchNorm, non-orbit batch", bn, _image(3, 2, 9), rot, rot, "untested",
                   kwargs=dict(mode="train", orbit_batch=False))


def train_dropout() -> Control:
    drop = nn.Sequential(nn.Identity(), nn.Dropout(0.5))
    rot = ImageRotation(C(4))
    return Control("train-mode dropout", drop, _image(2, 2, 9), rot, rot, "untested", kwargs=dict(mode="train"))


NEGATIVE: list[Callable[[], Control]] = [
    unconstrained_conv,
    componentwise_nonlinearity,
    vector_bias,
    stride2_even_grid,
    coordinate_concat,
    add_fixed_vector_3d,
    group_blind_permutation,
    train_batchnorm_non_orbit,
    train_dropout,
]


# ----------------------------------------------------------------------------------- positive
def escnn_c8_stack(fields: int = 2, size: int = 17) -> Any:
    """escnn R2Conv -> ReLU -> R2Conv -> ReLU -> GroupPooling for C8: a trivial input field to
    ``fields`` regular fields and back to ``fields`` invariant fields."""
    from escnn import nn as enn

    _, tin, treg = _c8_types(fields)
    torch.manual_seed(6)
    return enn.SequentialModule(
        enn.R2Conv(tin, treg, 5, padding=2),
        enn.ReLU(treg),
        enn.R2Conv(treg, treg, 5, padding=2),
        enn.ReLU(treg),
        enn.GroupPooling(treg),
    )


def escnn_c8_float32() -> Control:
    net = escnn_c8_stack()
    return Control("escnn C8 stack, float32", net, _image(2, 1, 17, seed=7), None, None, "passed",
                   elements=[0, 2, 4, 6])


def escnn_c8_float64() -> Control:
    net = escnn_c8_stack()
    return Control("escnn C8 stack, float64 (deep copy)", net, _image(2, 1, 17, seed=7), None, None, "passed",
                   elements=[0, 2, 4, 6], kwargs=dict(dtype=torch.float64))


def escnn_stride2_odd_grid() -> Control:
    """The negative control's layer on a 17x17 grid: the centre 8 is on the subsampled grid."""
    conv, x = _strided(17)
    return Control("stride-2 R2Conv on an odd grid (17x17)", conv, x, None, None, "passed",
                   elements=[0, 2, 4, 6])


def emlp_linear(group: str = "SO2", dtype: torch.dtype = torch.float64, seed: int = 8) -> tuple[nn.Module, Any, Any]:
    """A linear map ``rep_in -> rep_out`` whose weight is a random combination of emlp's
    ``(rep_in >> rep_out).equivariant_basis()`` (computed in float64)."""
    import emlp.groups as eg
    import emlp.reps as er
    from jax.experimental import enable_x64

    G = eg.SO(2) if group == "SO2" else eg.SO(3)
    rin = 2 * er.V(G) + er.Scalar(G)
    # V -> V**2 is left out: emlp solves that basis iteratively, to only ~1e-8 in float64, which the
    # float64 tolerance (1e-10) rightly flags.
    rout = er.V(G) + 2 * er.Scalar(G)
    with enable_x64():
        basis = np.asarray((rin >> rout).equivariant_basis().to_dense(), dtype=np.float64)
    coef = np.random.default_rng(seed).standard_normal(basis.shape[1])
    weight = (basis @ coef).reshape(rout.size(), rin.size())
    lin = nn.Linear(rin.size(), rout.size(), bias=False).to(torch.float64)
    with torch.no_grad():
        lin.weight.copy_(torch.from_numpy(weight))
    return lin.to(dtype), rin, rout


def emlp_so2_linear() -> Control:
    lin, rin, rout = emlp_linear("SO2")
    x = torch.randn(4, rin.size(), generator=_gen(9), dtype=torch.float64)
    return Control("emlp SO(2) equivariant linear map", lin, x, RepAction(rin), RepAction(rout), "passed")


def emlp_so3_linear() -> Control:
    lin, rin, rout = emlp_linear("SO3")
    x = torch.randn(4, rin.size(), generator=_gen(10), dtype=torch.float64)
    return Control("emlp SO(3) equivariant linear map", lin, x, RepAction(rin), RepAction(rout), "passed")


def train_batchnorm_orbit() -> Control:
    """The same train-mode BatchNorm, checked on an orbit batch (built by the check)."""
    bn = nn.BatchNorm2d(2)
    rot = ImageRotation(C(4))
    return Control("train-mode BatchNorm, orbit batch", bn, _image(3, 2, 9), rot, rot, "passed",
                   kwargs=dict(mode="train"))


POSITIVE: list[Callable[[], Control]] = [
    escnn_c8_float32,
    escnn_c8_float64,
    escnn_stride2_odd_grid,
    emlp_so2_linear,
    emlp_so3_linear,
    train_batchnorm_orbit,
]
