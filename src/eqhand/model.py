r"""EqHandModel: the paper's rotation-equivariant model, its four stages assembled (Figure 4).

``image -> Encoder -> VectorMap -> Projection3D -> Decoder -> CameraFrame``:

==============  =================================  ============================================
stage           representation in -> out           shapes
==============  =================================  ============================================
encoder         image (C8 on Z^2) -> regular       ``(B, 3, H, W) -> (B, 8 c, H/32, W/32)``
vector_map      regular fields -> ``v * V(SO(2))`` ``-> (B, v, 2)``
projection      ``v V(SO(2)) -> k (V + 1)``        ``-> (B, k, 3)`` (x, y from V; z a scalar)
decoder         ``k V(SO(3)) -> 954 V(SO(3))``     ``-> (B, 954, 3)`` (math frame, O(1) units)
camera_frame    ``v -> s v P``, P = diag(1,-1,-1)  ``-> (B, 954, 3)`` (camera frame, mm)
==============  =================================  ============================================

End-to-end identity (camera frame, docs/CONVENTIONS.md), exact for the C4 elements on the pixel
grid:

.. math::

    M(\mathrm{rot}_{ccw}(x, k \cdot 90^\circ)) = M(x)\, R_z(-k \cdot 90^\circ)^\top .

Inside, the C8 element of angle theta acts by ``R(theta)`` on the vector map's output and by
``Rz(theta)`` in the 3D stages (the canonical embedding); ``P Rz(theta) P = Rz(-theta)``.

Why the output needs no offset: every stage rotates about the origin and an SO(3)-equivariant map
``V -> V`` has no bias, so the decoder cannot add a fixed template. That is what we want here:
the targets are root-relative (the wrist at the origin, which lies on the rotation axis), so the
origin of the output is the rotation centre. The mesh's shape comes from the 3D points the
projection infers (their z is an invariant scalar) through the decoder's nonlinear layers, and the
network works in O(1) units (``output_scale_mm``, 100 mm by default). An offset added to the output
(e.g. the authors' ``(x + 16.87) / 67.14 - 0.5`` normalisation undone about another origin) would
break the identity: the tests check that the end-to-end check flags such a model.

Per-layer blame: the stages are attributes (``model.encoder``, ``model.vector_map``, ...; in order in
``model.stages``) and each declares ``in_rep``/``out_rep`` (eqcheck representations, parsable
text ``str(rep)``), or escnn ``in_type``/``out_type`` where the data are fields on the pixel grid
(the encoder, the vector map's input). The chain of declarations is checked when the model is
built, and data between stages are points as rows, ``(B, n, d)``, from the vector map on.

dtype and device: ``model.to(device)`` and ``model.to(torch.float64)`` both work; the encoder holds
private copies of its escnn tensors, so an in-place cast does not poison escnn's shared cache
(``copy.deepcopy(model).to(torch.float64)`` also works, in train and eval mode).
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from eqcheck.actions import ImageToMesh
from eqcheck.groups import C
from eqcheck.representations import Representation
from eqhand.sizes import EqHandConfig, config_for
from eqhand.stages.chain import check_chain
from eqhand.stages.encoder import Encoder
from eqhand.stages.frame import CameraFrame
from eqhand.stages.vector_map import VectorMap

__all__ = ["EqHandConfig", "EqHandModel", "model_config"]


def model_config(size: str = "small", **overrides) -> EqHandConfig:
    """The :class:`EqHandConfig` of model size ``size`` (:data:`eqhand.sizes.SIZES`) with ``overrides``."""
    return config_for("emlp", size, **overrides)


class EqHandModel(nn.Module):
    """Image ``(B, 3, H, W)`` in [0, 1] -> root-relative camera-frame mesh ``(B, out_points, 3)`` in mm.

    **Arguments:**

    - ``config``: an :class:`eqhand.sizes.EqHandConfig` (default: the ``paper`` size).
    - ``projection``, ``decoder``: optional prebuilt stage modules with the same interfaces as
      :class:`eqhand.stages.Projection3D` / :class:`eqhand.stages.Decoder` (``(B, v, 2) -> (B, k, 3)``
      and ``(B, k, 3) -> (B, out_points, 3)``, equivariant, declaring ``in_rep``/``out_rep``); by
      default they are built from ``config``.

    A sequential container: at build time every link ``stage[i].out == stage[i+1].in`` is checked
    on C_N through the embedding C_N -> SO(2) -> SO(3) (:mod:`eqhand.stages.chain`; a mismatch raises
    :class:`eqhand.stages.chain.RepresentationMismatch`). The model declares ``in_type`` (the
    image), ``out_rep`` (camera-frame points) and its end-to-end action :attr:`symmetry`.
    """

    def __init__(
        self,
        config: EqHandConfig | None = None,
        *,
        projection: nn.Module | None = None,
        decoder: nn.Module | None = None,
    ) -> None:
        super().__init__()
        config = config or EqHandConfig()
        self.config = config
        encoder = Encoder.from_config(config)
        vector_map = VectorMap.from_config(config)
        # The EMLP stages import emlp (jax): only when they are built here, not for injected stand-ins.
        if projection is None:
            from eqhand.stages.projection import Projection3D

            projection = Projection3D.from_config(config)
        if decoder is None:
            from eqhand.stages.decoder import Decoder

            decoder = Decoder.from_config(config)
        camera_frame = CameraFrame.from_config(config)
        self.stages = nn.ModuleDict(
            dict(encoder=encoder, vector_map=vector_map, projection=projection, decoder=decoder, camera_frame=camera_frame)
        )
        check_chain(self.stages, C(config.order).element(index=1))

    # The stages by name (per-layer blame, parameter table).
    @property
    def encoder(self) -> Encoder:
        return self.stages["encoder"]

    @property
    def vector_map(self) -> VectorMap:
        return self.stages["vector_map"]

    @property
    def projection(self) -> nn.Module:
        return self.stages["projection"]

    @property
    def decoder(self) -> nn.Module:
        return self.stages["decoder"]

    @property
    def camera_frame(self) -> CameraFrame:
        return self.stages["camera_frame"]

    @property
    def in_type(self):
        """The encoder's input field type (3 trivial fields on Z^2): what the image is."""
        return self.encoder.in_type

    @property
    def out_rep(self) -> Representation:
        """The camera frame's output representation (SO(3) on camera-frame points)."""
        return self.camera_frame.out_rep

    @property
    def symmetry(self) -> ImageToMesh:
        """The end-to-end action: C_N turns the image counter-clockwise and the mesh by ``Rz(-theta)``."""
        return ImageToMesh(C(self.config.order))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, 3, H, W)`` images in [0, 1] -> ``(B, out_points, 3)`` camera-frame vertices in mm (the stages in order)."""
        for stage in self.stages.values():
            x = stage(x)
        return x

    def export(self) -> nn.Module:
        """An inference copy (eval mode) whose encoder is escnn's plain-torch export; this model is unchanged."""
        was_training = self.training
        self.eval()
        stages = copy.deepcopy(self.stages)
        stages["encoder"] = self.encoder.export()
        self.train(was_training)
        return _Exported(stages).eval()


class _Exported(nn.Module):
    """The exported model: the same stages run in order on plain tensors."""

    def __init__(self, stages: nn.ModuleDict) -> None:
        super().__init__()
        self.stages = stages

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for stage in self.stages.values():
            x = stage(x)
        return x
