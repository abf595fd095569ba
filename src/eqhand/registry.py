"""``build_model(name, preset, **overrides)``: every model of the comparison by name.

=========  =====================================================  ==============================
name       model                                                  config (``**overrides``)
=========  =====================================================  ==============================
``emlp``   :class:`eqhand.model.EqHandModel` (rotation-equivariant) :class:`eqhand.model.EqHandConfig`
``mlp``    :class:`eqhand.baselines.MLPBaseline`                  :class:`eqhand.baselines.BaselineConfig`
``gnn``    :class:`eqhand.baselines.GNNBaseline`                  :class:`eqhand.baselines.BaselineConfig`
=========  =====================================================  ==============================

Presets: ``paper`` (the paper's sizes, Table 3), ``small`` and ``cpu`` (the same: trains on 2 CPU
cores at 64x64). Every model maps ``(B, 3, H, W)`` float images in [0, 1] to ``(B, 954, 3)``
root-relative camera-frame vertices in mm (docs/CONVENTIONS.md). The baselines' flatten layer
fixes ``H = W = image_size`` (paper 256, small 64; override ``image_size=`` to change it); the
equivariant model accepts any ``H = W`` divisible by 32.

The GNN's mesh topology is the hand template's (:mod:`eqhand.hand.template`) unless ``faces=``
is given. ``device``: ``None`` keeps the module on the CPU, ``"auto"`` picks CUDA when available.

>>> model = build_model("mlp", "small")
>>> model(torch.rand(2, 3, 64, 64)).shape
torch.Size([2, 954, 3])
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

__all__ = ["MODEL_NAMES", "PRESET_NAMES", "build_model", "default_device", "template_faces"]

MODEL_NAMES = ("emlp", "mlp", "gnn")
PRESET_NAMES = ("paper", "small", "cpu")


def default_device() -> torch.device:
    """CUDA when available, else the CPU."""
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def template_faces() -> torch.Tensor:
    """The hand template's faces ``(F, 3)`` int64 (the GNN's topology)."""
    try:
        from eqhand.hand.template import template
    except ImportError as exc:  # pragma: no cover - the template ships with eqhand
        raise RuntimeError(
            "the GNN baseline needs the mesh topology from eqhand.hand.template, which failed to import "
            f"({exc}); pass faces=... to build_model"
        ) from exc
    return torch.as_tensor(template().faces, dtype=torch.int64)


def build_model(
    name: str,
    preset: str = "small",
    *,
    device: str | torch.device | None = None,
    faces: Any = None,
    **overrides: Any,
) -> nn.Module:
    """Build model ``name`` (``emlp``/``mlp``/``gnn``) at ``preset`` size with config ``overrides``."""
    if name not in MODEL_NAMES:
        raise ValueError(f"unknown model {name!r}; choose one of {list(MODEL_NAMES)}")
    if preset not in PRESET_NAMES:
        raise ValueError(f"unknown preset {preset!r} for model {name!r}; choose one of {list(PRESET_NAMES)}")
    if faces is not None and name != "gnn":
        raise ValueError(f"faces=... sets the GNN decoder's topology; model {name!r} takes none")
    if name == "emlp":
        from eqhand.model import EqHandModel, model_config

        model: nn.Module = EqHandModel(model_config(preset, **overrides))
    else:
        from eqhand.baselines import GNNBaseline, MLPBaseline, baseline_config, chebyshev_laplacian

        config = baseline_config(preset, **overrides)
        if name == "mlp":
            model = MLPBaseline(config)
        else:
            faces = template_faces() if faces is None else torch.as_tensor(faces, dtype=torch.int64)
            model = GNNBaseline(config, laplacian=chebyshev_laplacian(faces, config.out_points))
    if device is not None:
        model = model.to(default_device() if device == "auto" else torch.device(device))
    return model
