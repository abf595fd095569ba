"""The paper's four stages, each a module a reader finds by name, plus the final change of frame.

* :class:`Encoder` (``encoder``): C8 steerable CNN, image -> regular fields (section 3.3).
* :class:`VectorMap` (``vector_map``): regular fields -> SO(2) vectors (section 3.4).
* :class:`Projection3D` (``projection``): SO(2) ``V -> V + scalar``, 3D points (section 3.5).
* :class:`Decoder` (``decoder``): SO(3) EMLP, points -> 954 mesh vertices (section 3.6).
* :class:`CameraFrame` (``frame``): math frame -> camera frame, ``v @ diag(1, -1, -1)``.

``Projection3D`` and ``Decoder`` are imported on first use (they import emlp).
"""

import importlib

from eqhand.stages.encoder import Encoder
from eqhand.stages.frame import CameraFrame
from eqhand.stages.vector_map import VectorMap

__all__ = ["CameraFrame", "Decoder", "Encoder", "Projection3D", "VectorMap"]

_LAZY = {"Projection3D": "eqhand.stages.projection", "Decoder": "eqhand.stages.decoder"}


def __getattr__(name: str):
    # Projection3D and Decoder import emlp (jax): loaded on first use, not with the package.
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'eqhand.stages' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
