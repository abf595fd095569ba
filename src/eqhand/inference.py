"""Inference: a checkpoint -> the model in eval mode, the mesh's faces, the image size, the camera
statistics and the preprocessing the model was trained with; no training code is imported.

``load_predictor(path)`` returns a :class:`Predictor` ``p`` with

    ``p(images) == p.model(resize_images(images, p.image_size))`` (under ``torch.no_grad``),

``images`` a float ``(B, 3, H, H)`` batch in [0, 1]; the resize is the training loader's exact
block average when ``p.image_size`` divides ``H`` (:mod:`eqhand.data.resize`). ``p.faces`` are the
template's faces ``(F, 3)`` (the output is ``(B, 954, 3)`` root-relative camera-frame mm) and
``p.camera`` the training data's mean focal length and depth (``None`` when the checkpoint has none).

The checkpoint's ``model_config`` (``{"name", "preset", "overrides"}``; ``"preset"`` is the model
size) is rebuilt through :func:`eqhand.registry.build_model`; a checkpoint trained on another mesh
topology is refused (:class:`eqhand.checkpoint.CheckpointMismatch`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from eqhand import checkpoint as ckpt_io
from eqhand.data.resize import resize_images
from eqhand.hand.template import template
from eqhand.registry import build_model, default_device

__all__ = ["Predictor", "load_predictor", "model_from_checkpoint", "build_model_from_config", "template_info"]

ModelFn = Callable[[Mapping[str, Any]], nn.Module]


def template_info() -> dict[str, Any]:
    """The mesh template's ``neighbours`` (one index list per vertex), ``faces`` ``(F, 3)`` and ``topology_hash``."""
    t = template()
    return {"neighbours": [list(map(int, n)) for n in t.neighbours()],
            "faces": torch.tensor(np.array(t.faces, dtype=np.int64)),
            "topology_hash": str(t.topology_hash())}


def build_model_from_config(model_config: Mapping[str, Any]) -> nn.Module:
    """``eqhand.registry.build_model(name, size, **overrides)`` (the size is stored as ``"preset"``)."""
    return build_model(model_config["name"], model_config["preset"], **dict(model_config.get("overrides", {})))


def model_from_checkpoint(checkpoint: str | os.PathLike | Mapping[str, Any], *, device: torch.device | str | None = None,
                          model_fn: ModelFn | None = None, topology_hash: str | None = None) -> tuple[nn.Module, dict[str, Any]]:
    """Rebuild the model a checkpoint describes, load its weights, put it in eval mode.

    ``topology_hash`` defaults to the current template's; a checkpoint trained on another mesh is
    refused (:class:`eqhand.checkpoint.CheckpointMismatch`).
    """
    ck = dict(checkpoint) if isinstance(checkpoint, Mapping) else ckpt_io.load_checkpoint(checkpoint)
    if topology_hash is None:
        topology_hash = template_info()["topology_hash"]
    fn = model_fn or build_model_from_config
    model = fn(ck["model_config"])
    ckpt_io.restore(ck, model, topology_hash=topology_hash, model_config=ck["model_config"], restore_rng=False)
    dev = torch.device(device) if device is not None else default_device()
    return model.to(dev).eval(), ck


@dataclass
class Predictor:
    """A trained model ready for images (see the module docstring for the identity it keeps)."""

    model: nn.Module
    checkpoint: dict[str, Any]
    faces: torch.Tensor
    image_size: int
    camera: dict[str, float] | None

    @property
    def device(self) -> torch.device:
        for p in self.model.parameters():
            return p.device
        return torch.device("cpu")

    def preprocess(self, images: torch.Tensor) -> torch.Tensor:
        """``(B, 3, H, H)`` float in [0, 1] -> the model's input ``(B, 3, S, S)`` on its device."""
        return resize_images(images.to(self.device), self.image_size)

    @torch.no_grad()
    def __call__(self, images: torch.Tensor) -> torch.Tensor:
        """``(B, 3, H, H)`` images -> ``(B, 954, 3)`` float32 root-relative camera-frame meshes (mm), on the CPU."""
        return self.model(self.preprocess(images)).float().cpu()


def load_predictor(checkpoint: str | os.PathLike | Mapping[str, Any], *, device: torch.device | str | None = None,
                   model_fn: ModelFn | None = None, topology_hash: str | None = None,
                   faces: torch.Tensor | None = None) -> Predictor:
    """The :class:`Predictor` of a checkpoint file, run directory or loaded checkpoint dict."""
    if faces is None or topology_hash is None:
        info = template_info()
        faces = info["faces"] if faces is None else faces
        topology_hash = info["topology_hash"] if topology_hash is None else topology_hash
    model, ck = model_from_checkpoint(checkpoint, device=device, model_fn=model_fn, topology_hash=topology_hash)
    size = int(ck["train_config"].get("image_size", 256))
    camera = ck.get("extra", {}).get("camera") or None
    return Predictor(model=model, checkpoint=ck, faces=torch.as_tensor(faces), image_size=size, camera=camera)
