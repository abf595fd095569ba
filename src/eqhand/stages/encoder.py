r"""Stage 1 of the paper (section 3.3): a C8 steerable CNN from an RGB image to regular fields.

The encoder is an escnn network on the gspace ``rot2dOnR2(8)`` (C8 acting on Z^2). It satisfies

.. math::

    E(\,g \cdot x\,) = g \cdot E(x), \qquad (g \cdot f)(u) = \rho_\mathrm{reg}(g)\, f(g^{-1} u),

for every C8 element ``g``: the image on the left is rotated counter-clockwise on screen
(docs/CONVENTIONS.md, escnn's convention), the latent on the right transforms as escnn's
``out_type`` says (a fibre permutation plus a pixel rotation). On the pixel grid the identity is
**exact** for the C4 elements (multiples of 90 degrees are pixel permutations) and only approximate
for the odd multiples of 45 degrees (they need interpolation).

Layout (the authors' public code, which used e2cnn): a stem ``R2Conv -> InnerBatchNorm -> ReLU``;
five residual blocks ``x -> relu(x + bn(conv(relu(bn(conv(x))))))``, each followed by a 2x2
``PointwiseMaxPool``; a final ``R2Conv`` to the latent fields. Kernel 5, padding 2, regular fields.
With 8 regular fields (64 channels) the encoder has 62,488 parameters, the paper's 0.06 M.

Shapes: input ``(B, 3, H, W)`` float in [0, 1] with ``H == W`` divisible by ``2**num_blocks``;
output a ``GeometricTensor`` of ``latent_fields`` regular fields, tensor
``(B, 8 * latent_fields, H / 2**num_blocks, W / 2**num_blocks)``.

Why 2x2 max pooling keeps 90 degrees exact: on an even-sized grid, rotating by 90 degrees about the
image centre maps the aligned 2x2 pooling windows onto each other. A stride-2 convolution on an
even size samples pixels 0, 2, 4, ... which the rotation maps onto the odd pixels, so exactness is
lost (``downsample="stride"`` builds that broken variant, for negative controls only).

Three escnn traps handled here (each tested):

* **Shared cache.** escnn shares sampled kernel bases between modules through a process-wide
  cache, so an in-place ``.to(torch.float64)`` of one module breaks every escnn module built later
  ("expected scalar type Float but found Double"). The encoder deep-copies its modules when built:
  ``encoder.to(torch.float64)`` is safe.
* **float32 bases.** escnn samples kernel bases at float32 points, so a float64 copy commutes
  with 90-degree rotations only to about 2e-7. The encoder keeps float64 bases projected onto the
  exactly C4-symmetric subspace, ``B(x) = mean_h rho_out(h)^-1 B(h x) rho_in(h)`` over the
  90-degree rotations h (a change of about 2e-8): float64 errors drop to about 1e-15 and float32
  ones stay at rounding.
* **Mode-dependent buffers.** R2Conv's expanded ``filter`` / ``expanded_bias`` exist only in some
  modes (and eval-mode filters carry an autograd graph, which blocks ``copy.deepcopy``). The
  encoder computes eval filters without a graph, leaves derived tensors (expanded filters, sampled
  bases) out of its ``state_dict`` and rebuilds them after loading: checkpoints load in any mode.

Example::

    >>> import torch
    >>> enc = Encoder(fields=2, latent_fields=2).eval()
    >>> enc(torch.rand(1, 3, 32, 32)).tensor.shape
    torch.Size([1, 16, 1, 1])
"""

from __future__ import annotations

import copy
import math
from typing import Literal

import numpy as np
import torch
from escnn import gspaces
from escnn import nn as enn

from eqhand.image_batch import check_image
from eqhand.sizes import EqHandConfig
from eqhand.stages.pooling import POOLINGS, Downsample2x, Pooling
from eqhand.errors import UsageError

__all__ = ["Encoder", "ResidualBlock", "ExportedEncoder", "check_image"]

Downsample = Literal["maxpool", "stride"]


class ResidualBlock(enn.EquivariantModule):
    r"""``x -> relu(x + bn(conv(relu(bn(conv(x))))))`` on one field type (equivariant: every part is).

    Shapes: ``(B, field_type.size, H, W) -> (B, field_type.size, H, W)`` (kernel ``k``, padding ``k // 2``).
    """

    def __init__(self, field_type: enn.FieldType, kernel_size: int = 5) -> None:
        super().__init__()
        self.in_type = self.out_type = field_type
        pad = kernel_size // 2
        self.body = enn.SequentialModule(
            enn.R2Conv(field_type, field_type, kernel_size, padding=pad),
            enn.InnerBatchNorm(field_type),
            enn.ReLU(field_type),
            enn.R2Conv(field_type, field_type, kernel_size, padding=pad),
            enn.InnerBatchNorm(field_type),
        )
        self.relu = enn.ReLU(field_type)

    def forward(self, x: enn.GeometricTensor) -> enn.GeometricTensor:
        return self.relu(x + self.body(x))

    def evaluate_output_shape(self, input_shape: tuple[int, ...]) -> tuple[int, ...]:
        return input_shape

    def export(self) -> torch.nn.Module:
        """A plain-torch copy (eval mode): ``relu(x + body(x))`` on tensors."""
        self.eval()
        return _ExportedResidual(self.body.export(), self.relu.export()).eval()


class _ExportedResidual(torch.nn.Module):
    def __init__(self, body: torch.nn.Module, relu: torch.nn.Module) -> None:
        super().__init__()
        self.body, self.relu = body, relu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.relu(x + self.body(x))


class Encoder(enn.EquivariantModule):
    r"""The C8 steerable-CNN encoder (see the module docstring for the identity and shapes).

    **Arguments:**

    - ``fields``: regular C8 fields in the stem and the residual blocks (8 -> 64 channels, the paper).
    - ``latent_fields``: regular fields out of the final convolution (default: ``fields``).
    - ``num_blocks``: residual blocks, each followed by a 2x2 max pool (5: 256 px -> 8 px).
    - ``kernel_size``: odd kernel size (5, padding 2, as the authors).
    - ``order``: the cyclic group C_N (8).
    - ``downsample``: ``"maxpool"`` (exact at 90 degrees) or ``"stride"`` (a stride-2 convolution:
      breaks exactness on even sizes; for negative controls).
    - ``pooling``: with ``downsample="maxpool"``, the 2x2 downsampling: ``"max"`` (the paper's,
      default), ``"average"`` or ``"antialiased"`` (a Gaussian blur, then the 2x2 average); all
      exact at 90 degrees; their 45-degree errors differ (:mod:`eqhand.stages.pooling`).

    Attributes ``in_type`` (3 trivial fields: R, G, B) and ``out_type`` (``latent_fields`` regular
    fields) are escnn ``FieldType`` s, read by eqcheck.
    """

    def __init__(
        self,
        fields: int = 8,
        latent_fields: int | None = None,
        *,
        num_blocks: int = 5,
        kernel_size: int = 5,
        order: int = 8,
        downsample: Downsample = "maxpool",
        pooling: Pooling = "max",
    ) -> None:
        super().__init__()
        latent_fields = fields if latent_fields is None else latent_fields
        for name, value, low in (("fields", fields, 1), ("latent_fields", latent_fields, 1),
                                 ("num_blocks", num_blocks, 0), ("order", order, 1)):
            if not isinstance(value, int) or value < low:
                raise UsageError(f"`{name}` must be an int >= {low}, got {value!r}")
        if not isinstance(kernel_size, int) or kernel_size < 1 or kernel_size % 2 == 0:
            raise UsageError(
                f"`kernel_size` must be a positive odd int (even kernels give an empty or unstable "
                f"steerable basis), got {kernel_size!r}"
            )
        if downsample not in ("maxpool", "stride"):
            raise UsageError(f"`downsample` must be 'maxpool' or 'stride', got {downsample!r}")
        self.fields, self.latent_fields, self.num_blocks = fields, latent_fields, num_blocks
        if pooling not in POOLINGS:
            raise UsageError(f"`pooling` must be one of {POOLINGS}, got {pooling!r}")
        self.kernel_size, self.order, self.downsample = kernel_size, order, downsample
        self.pooling = pooling

        gspace = gspaces.rot2dOnR2(N=order)
        self.gspace = gspace
        self.in_type = enn.FieldType(gspace, 3 * [gspace.trivial_repr])
        hidden = enn.FieldType(gspace, fields * [gspace.regular_repr])
        self.out_type = enn.FieldType(gspace, latent_fields * [gspace.regular_repr])
        pad = kernel_size // 2

        layers: list[enn.EquivariantModule] = [
            enn.R2Conv(self.in_type, hidden, kernel_size, padding=pad),
            enn.InnerBatchNorm(hidden),
            enn.ReLU(hidden),
        ]
        for _ in range(num_blocks):
            layers.append(ResidualBlock(hidden, kernel_size))
            if downsample == "maxpool":
                layers.append(enn.PointwiseMaxPool2D(hidden, 2) if pooling == "max" else Downsample2x(hidden, pooling))
            else:
                layers.append(enn.R2Conv(hidden, hidden, 3, padding=1, stride=2))
        layers.append(enn.R2Conv(hidden, self.out_type, kernel_size, padding=pad))
        # Private copies: escnn shares sampled kernel bases between modules through a cache, and an
        # in-place dtype cast would otherwise change them for every escnn module built later.
        self.net = copy.deepcopy(enn.SequentialModule(*layers))
        # float64 bases, exactly symmetric under the 90-degree rotations (not buffers: never cast).
        self._exact_bases = _exact_bases(self)
        _restore_exact_bases(self)

        self._register_state_dict_hook(_drop_derived)
        self._register_load_state_dict_pre_hook(_fill_derived, with_module=True)
        self.register_load_state_dict_post_hook(_after_load)

    @classmethod
    def from_config(cls, config: EqHandConfig) -> "Encoder":
        """The encoder of :class:`eqhand.sizes.EqHandConfig` ``config`` (its sizes alone)."""
        return cls(config.encoder_fields, config.latent_fields, num_blocks=config.num_blocks,
                   kernel_size=config.kernel_size, order=config.order, pooling=config.encoder_pooling)

    def _apply(self, fn, recurse: bool = True):
        # .to(dtype / device), .double(), .cuda(): then put the exact bases back and, in eval mode,
        # re-expand the cached filters from them (a cast of a float32 filter is not exact).
        out = super()._apply(fn, recurse)
        _restore_exact_bases(self)
        _reexpand_eval_filters(self)
        return out

    def train(self, mode: bool = True) -> "Encoder":
        """Set the mode; in eval mode escnn caches each expanded filter, here as a constant (no graph).

        escnn builds the eval-mode filters with autograd on, which makes an eval-mode module
        impossible to ``copy.deepcopy`` ("Only Tensors created explicitly by the user ...").
        """
        with torch.no_grad():
            return super().train(mode)

    @property
    def multiple(self) -> int:
        """The image side must be a multiple of this (``2**num_blocks``)."""
        return 2**self.num_blocks

    def forward(self, x: torch.Tensor | enn.GeometricTensor) -> enn.GeometricTensor:
        """``(B, 3, H, W)`` image (tensor or GeometricTensor of ``in_type``) -> GeometricTensor of ``out_type``."""
        if isinstance(x, enn.GeometricTensor):
            if x.type != self.in_type:
                raise ValueError(f"expected a GeometricTensor of type {self.in_type}, got {x.type}")
            x = x.tensor
        check_image(x, channels=self.in_type.size, multiple=self.multiple)
        return self.net(enn.GeometricTensor(x, self.in_type))

    def evaluate_output_shape(self, input_shape: tuple[int, ...]) -> tuple[int, ...]:
        b, _, h, w = input_shape
        return (b, self.out_type.size, h // self.multiple, w // self.multiple)

    def export(self, fast: bool = True) -> "ExportedEncoder":
        """A plain-torch copy for inference (eval mode, no escnn type checks); this module is unchanged.

        ``fast``: fold each BatchNorm into the convolution before it (:func:`eqhand.nn.fold.fold_batchnorm`,
        equal up to float rounding) and run channels-last (oneDNN's native layout); ``False`` keeps
        escnn's export as it is (the same operations as the live module).
        """
        from eqhand.nn.fold import fold_batchnorm

        was_training = self.training
        net = copy.deepcopy(self.net).eval()
        plain = net.export().eval()
        if fast:
            plain = fold_batchnorm(plain).to(memory_format=torch.channels_last)
        exported = ExportedEncoder(plain, self.in_type, self.out_type, self.multiple, channels_last=fast)
        self.train(was_training)
        return exported.eval()


# ---- escnn internals: exact bases and derived buffers ---------------------------------------

def _r2convs(module: torch.nn.Module):
    # remove_duplicate=False: escnn shares basis modules between convolutions; list every path.
    return [(n, m) for n, m in module.named_modules(remove_duplicate=False) if isinstance(m, enn.R2Conv)]


def _exact_bases(encoder: "Encoder") -> dict[str, torch.Tensor]:
    """float64 copies of every sampled basis, projected onto the C4-symmetric subspace.

    A basis element B (o, i, p) on grid points p is equivariant iff
    ``B(h x) = rho_out(h) B(x) rho_in(h)^-1`` for the rotations h that map the grid onto itself;
    the mean of ``rho_out(h)^-1 B(h x) rho_in(h)`` over them is the orthogonal projection.
    """
    from escnn.nn.modules.basismanager.basisexpansion_singleblock import SingleBlockBasisExpansion
    from escnn.nn.modules.conv.rd_convolution import get_grid_coords

    group = encoder.gspace.fibergroup
    quarter = [k for k in range(encoder.order) if (4 * k) % encoder.order == 0]  # angles in 90 deg steps
    out: dict[str, torch.Tensor] = {}
    done: dict[int, torch.Tensor] = {}
    for conv_name, conv in _r2convs(encoder):
        points = get_grid_coords(2, conv.kernel_size, conv.dilation)  # (p, 2): (x right, y up)
        lookup = {tuple(np.rint(q).astype(int)): i for i, q in enumerate(points)}
        perms = []
        for k in quarter:
            c, s_ = round(math.cos(2 * math.pi * k / encoder.order)), round(math.sin(2 * math.pi * k / encoder.order))
            rot = np.array([[c, -s_], [s_, c]])
            perms.append((k, [lookup[tuple(np.rint(rot @ q).astype(int))] for q in points]))
        for block_name, block in conv.named_modules(remove_duplicate=False):
            if not isinstance(block, SingleBlockBasisExpansion):
                continue
            name = ".".join(x for x in (conv_name, block_name, "sampled_basis") if x)
            if id(block) in done:  # shared by several convolutions: one basis
                out[name] = done[id(block)]
                continue
            basis = block.sampled_basis.detach().to(torch.float64, copy=True)  # (k, o, i, p)
            acc = torch.zeros_like(basis)
            for k, perm in perms:
                g = group.element(k)
                rho_out = torch.as_tensor(block.basis.out_repr(g), dtype=torch.float64)
                rho_in = torch.as_tensor(block.basis.in_repr(g), dtype=torch.float64)
                acc += torch.einsum("ao,kabp,bi->koip", rho_out, basis[..., perm], rho_in)
            out[name] = done[id(block)] = (acc / len(perms)).cpu()
    return out


def _restore_exact_bases(encoder: "Encoder") -> None:
    for name, exact in encoder._exact_bases.items():
        owner, leaf = name.rsplit(".", 1)
        mod = encoder.get_submodule(owner)
        current = mod._buffers[leaf]
        mod._buffers[leaf] = exact.to(device=current.device, dtype=current.dtype)


def _reexpand_eval_filters(module: torch.nn.Module) -> None:
    for _, conv in _r2convs(module):
        if not conv.training:
            with torch.no_grad():
                weight, bias = conv.expand_parameters()
            conv.register_buffer("filter", weight)
            if bias is not None:
                conv.register_buffer("expanded_bias", bias)


def _derived_names(module: torch.nn.Module) -> set[str]:
    """Buffers escnn derives from the weights or the group: expanded filters, sampled bases."""
    from escnn.nn.modules.basismanager.basisexpansion_singleblock import SingleBlockBasisExpansion

    names = set()
    for prefix, sub in module.named_modules(remove_duplicate=False):
        leaves = ("filter", "expanded_bias") if isinstance(sub, enn.R2Conv) else (
            ("sampled_basis",) if isinstance(sub, SingleBlockBasisExpansion) else ())
        names |= {f"{prefix}.{b}" if prefix else b for b in leaves if b in sub._buffers}
    return names


_DERIVED_LEAVES = ("filter", "expanded_bias", "sampled_basis")


def _drop_derived(module, state_dict, prefix, local_metadata):
    for name in _derived_names(module):
        state_dict.pop(prefix + name, None)
    return state_dict


def _fill_derived(module, state_dict, prefix, local_metadata, strict, missing, unexpected, errors):
    current = _derived_names(module)
    for key in [k for k in state_dict if k.startswith(prefix) and k.rsplit(".", 1)[-1] in _DERIVED_LEAVES]:
        if key[len(prefix):] not in current:
            del state_dict[key]  # saved in another mode (or by plain escnn): not a buffer here
    for name in current:
        state_dict[prefix + name] = module.get_buffer(name)  # derived: keep ours, rebuilt below


def _after_load(module, incompatible_keys) -> None:
    _restore_exact_bases(module)
    _reexpand_eval_filters(module)


class ExportedEncoder(torch.nn.Module):
    """The exported encoder: ``(B, 3, H, W)`` tensor -> ``(B, out_type.size, H / m, W / m)`` tensor.

    Same function as the live :class:`Encoder` in eval mode; carries ``in_type`` / ``out_type`` so
    that eqcheck reads the same representations.
    """

    def __init__(self, net: torch.nn.Module, in_type: enn.FieldType, out_type: enn.FieldType, multiple: int,
                 *, channels_last: bool = False) -> None:
        super().__init__()
        self.net = net
        self.in_type, self.out_type, self.multiple = in_type, out_type, multiple
        self.channels_last = channels_last

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        check_image(x, channels=self.in_type.size, multiple=self.multiple)
        if not self.channels_last:
            return self.net(x)
        return self.net(x.contiguous(memory_format=torch.channels_last)).contiguous()
