r"""The paper's two non-equivariant baselines, assembled: ``MLPBaseline`` and ``GNNBaseline``.

* **MLP**: conventional CNN encoder with MLP layers at its end -> MLP reshaper -> MLP decoder.
* **GNN**: the same encoder and reshaper -> Chebyshev graph-convolution decoder on the mesh.

Both map ``(B, 3, H, W)`` float images in [0, 1] to ``(B, out_points, 3)`` root-relative
camera-frame vertices in millimetres (docs/CONVENTIONS.md): the decoders work in O(1) units and
the output is multiplied by ``output_scale_mm``. Neither is rotation-equivariant.

Sizes (:data:`eqhand.sizes.SIZES`, config :class:`eqhand.sizes.BaselineConfig`): ``paper``
reproduces the sizes of the paper's Table 3 (the widths are not given in the paper; these are
chosen to match its per-component counts: encoder 236.04 M vs 235.73 M, reshaper 11.73 M vs
11.73 M, MLP decoder 45.81 M vs 45.80 M, GNN decoder 0.56 M vs 0.56 M); ``small`` trains on 2 CPU
cores at 64x64. Count the paper size on the meta device (``torch.device("meta")``): it has 294 M
parameters.
"""

from __future__ import annotations

import torch
from torch import nn

from eqhand.baselines.cnn_encoder import CNNEncoder
from eqhand.baselines.gnn_decoder import GNNDecoder
from eqhand.baselines.mlp_decoder import MLPDecoder
from eqhand.baselines.reshaper import MLPReshaper
from eqhand.sizes import BaselineConfig, config_for
from eqhand.errors import UsageError

__all__ = ["BaselineConfig", "MLPBaseline", "GNNBaseline", "baseline_config"]


def baseline_config(size: str = "small", **overrides) -> BaselineConfig:
    """The :class:`BaselineConfig` of model size ``size`` (:data:`eqhand.sizes.SIZES`) with ``overrides``."""
    return config_for("cnn", size, **overrides)


class _Baseline(nn.Module):
    def __init__(self, config: BaselineConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = CNNEncoder(
            config.image_size, config.channels, num_blocks=config.num_blocks, kernel_size=config.kernel_size,
            mlp_widths=config.encoder_widths, latent=config.latent,
        )
        self.reshaper = MLPReshaper(config.latent, config.reshaper_out, config.reshaper_hidden)
        self.output_scale_mm = float(config.output_scale_mm)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, 3, H, W)`` images in [0, 1] -> ``(B, out_points, 3)`` camera-frame vertices in mm."""
        return self.decoder(self.reshaper(self.encoder(x))) * self.output_scale_mm


class MLPBaseline(_Baseline):
    """CNN encoder + MLP head -> MLP reshaper -> MLP decoder (no symmetry)."""

    def __init__(self, config: BaselineConfig | None = None) -> None:
        config = config or BaselineConfig()
        super().__init__(config)
        self.decoder = MLPDecoder(config.reshaper_out, config.out_points, config.decoder_hidden)


class GNNBaseline(_Baseline):
    """CNN encoder + MLP head -> MLP reshaper -> Chebyshev GNN decoder on the mesh (no rotation symmetry).

    ``laplacian``: the rescaled mesh Laplacian ``(N, N)`` with ``N == config.out_points``
    (:func:`eqhand.baselines.chebyshev.chebyshev_laplacian` of the template's faces).
    """

    def __init__(self, config: BaselineConfig | None = None, *, laplacian: torch.Tensor) -> None:
        config = config or BaselineConfig()
        super().__init__(config)
        if laplacian.shape[0] != config.out_points:
            raise UsageError(
                f"the Laplacian is for a mesh of {laplacian.shape[0]} vertices, but out_points = "
                f"{config.out_points}; pass the template's Laplacian or set out_points"
            )
        self.decoder = GNNDecoder(laplacian, config.reshaper_out, config.gnn_hidden, config.cheb_k)
