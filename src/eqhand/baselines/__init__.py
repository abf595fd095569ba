"""The paper's non-equivariant baselines: MLP (CNN + MLP reshaper + MLP decoder) and GNN
(CNN + MLP reshaper + Chebyshev graph-convolution decoder, Ge et al. 2019)."""

from eqhand.baselines.chebyshev import ChebConv, chebyshev_laplacian
from eqhand.baselines.cnn_encoder import CNNEncoder
from eqhand.baselines.gnn_decoder import GNNDecoder
from eqhand.baselines.mlp_decoder import MLPDecoder
from eqhand.baselines.models import BaselineConfig, GNNBaseline, MLPBaseline, baseline_config
from eqhand.baselines.reshaper import MLPReshaper

__all__ = [
    "BaselineConfig",
    "ChebConv",
    "CNNEncoder",
    "GNNBaseline",
    "GNNDecoder",
    "MLPBaseline",
    "MLPDecoder",
    "MLPReshaper",
    "baseline_config",
    "chebyshev_laplacian",
]
