"""The registry: every model of the comparison by name, its config family, sizes and schedules.

``build_model(name, size, **overrides)`` builds model ``name`` at model size ``size`` (a name of
:data:`eqhand.sizes.SIZES`) with config ``overrides``:

=========  =====================================================  ==============================
name       model                                                  config (``**overrides``)
=========  =====================================================  ==============================
``emlp``   :class:`eqhand.model.EqHandModel` (rotation-equivariant) :class:`eqhand.sizes.EqHandConfig`
``mlp``    :class:`eqhand.baselines.MLPBaseline`                  :class:`eqhand.sizes.BaselineConfig`
``gnn``    :class:`eqhand.baselines.GNNBaseline`                  :class:`eqhand.sizes.BaselineConfig`
=========  =====================================================  ==============================

The names a user chooses from, each defined once and read from here by the CLI and the parameter
table: :data:`MODEL_NAMES` (this table), :data:`SIZE_NAMES` (how big: :mod:`eqhand.sizes`) and
:data:`SCHEDULE_NAMES` (how trained: :mod:`eqhand.presets`; each schedule picks a size).

Every model maps ``(B, 3, H, W)`` float images in [0, 1] to ``(B, 954, 3)`` root-relative
camera-frame vertices in mm (docs/CONVENTIONS.md). The baselines' flatten layer fixes
``H = W = image_size`` (paper 256, small 64; override ``image_size=`` to change it); the
equivariant model accepts any ``H = W`` divisible by 32.

The GNN's mesh topology is the hand template's (:mod:`eqhand.hand.template`) unless ``faces=``
is given. ``device``: ``None`` keeps the module on the CPU, ``"auto"`` picks CUDA when available.

>>> model = build_model("mlp", "small")
>>> model(torch.rand(2, 3, 64, 64)).shape
torch.Size([2, 954, 3])
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from eqhand.baselines import GNNBaseline, MLPBaseline, chebyshev_laplacian
from eqhand.distributed import default_device
from eqhand.errors import UsageError
from eqhand.hand.template import template
from eqhand.presets import SCHEDULE_NAMES, SCHEDULES
from eqhand.sizes import SIZE_NAMES, SIZES, config_for, unknown_name

__all__ = ["ModelSpec", "MODELS", "MODEL_NAMES", "SIZE_NAMES", "SCHEDULE_NAMES", "build_model", "check_model",
           "check_size", "default_device", "template_faces"]


@dataclass(frozen=True)
class ModelSpec:
    """One registered model: its ``name``, config ``family`` (a key of :data:`eqhand.sizes.FAMILIES`),
    whether it takes mesh ``faces`` (the GNN's topology), a one-line ``summary`` and its ``build``
    function ``(config, faces) -> nn.Module``."""

    name: str
    family: str
    summary: str
    build: Callable[[Any, Any], nn.Module]
    takes_faces: bool = False


def template_faces() -> torch.Tensor:
    """The hand template's faces ``(F, 3)`` int64 (the GNN's topology)."""
    return torch.as_tensor(template().faces, dtype=torch.int64)


def _build_emlp(config: Any, faces: Any) -> nn.Module:
    # eqhand.model imports escnn, which switches jax to x64: import it only when an EMLP is built.
    from eqhand.model import EqHandModel

    return EqHandModel(config)


def _build_gnn(config: Any, faces: Any) -> nn.Module:
    faces = template_faces() if faces is None else torch.as_tensor(faces, dtype=torch.int64)
    return GNNBaseline(config, laplacian=chebyshev_laplacian(faces, config.out_points))


#: The registered models, by name.
MODELS: dict[str, ModelSpec] = {spec.name: spec for spec in (
    ModelSpec("emlp", "emlp", "rotation-equivariant: C8 CNN -> SO(2) vectors -> SO(2) EMLP -> SO(3) EMLP",
              _build_emlp),
    ModelSpec("mlp", "cnn", "baseline: CNN + MLP reshaper + MLP decoder", lambda config, faces: MLPBaseline(config)),
    ModelSpec("gnn", "cnn", "baseline: CNN + MLP reshaper + Chebyshev graph decoder", _build_gnn, takes_faces=True),
)}
MODEL_NAMES: tuple[str, ...] = tuple(MODELS)


def check_model(name: str) -> ModelSpec:
    """The registered model ``name``, else :class:`eqhand.errors.UsageError` listing the names."""
    if name not in MODELS:
        raise unknown_name("model", name, MODEL_NAMES)
    return MODELS[name]


def check_size(size: str, model: str = "") -> str:
    """``size`` when it names a model size, else :class:`eqhand.errors.UsageError` (with a hint when
    ``size`` is a schedule's name)."""
    if size not in SIZES:
        fix = (f"{size!r} is a training schedule; it trains the {SCHEDULES[size]['base']['model_preset']!r} size"
               if size in SCHEDULES else "")
        kind = f"model size (of {model!r})" if model else "model size"
        raise unknown_name(kind, size, SIZE_NAMES, fix)
    return size


def build_model(
    name: str,
    size: str = "small",
    *,
    device: str | torch.device | None = None,
    faces: Any = None,
    **overrides: Any,
) -> nn.Module:
    """Build model ``name`` (:data:`MODEL_NAMES`) at model size ``size`` (:data:`SIZE_NAMES`) with config ``overrides``."""
    spec = check_model(name)
    check_size(size, name)
    if faces is not None and not spec.takes_faces:
        raise UsageError(f"faces=... sets the GNN decoder's topology; model {name!r} takes none")
    model = spec.build(config_for(spec.family, size, **overrides), faces)
    if device is not None:
        model = model.to(default_device() if device == "auto" else torch.device(device))
    return model
