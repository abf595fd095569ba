r"""Inference: a checkpoint -> a :class:`Predictor` holding everything a prediction needs, resolved once.

``load_predictor(path)`` reads the checkpoint, rebuilds the model (eval mode) through a
:class:`eqhand.blueprint.Blueprint`, and resolves the mesh (faces, topology hash, neighbours), the
joint regressor saved with the model, the image size, the camera statistics and the handedness:
nothing of that is looked up again per image. A :class:`Predictor` ``p`` keeps

    ``p.predict(images).vertices == predict_hand(p.model, x, p.handedness(x))``,
    ``x = p.preprocess(images) = resize_images(images, p.image_size)`` (under ``torch.no_grad``),

``images`` a float ``(B, 3, H, H)`` batch in [0, 1]; the resize is the training loader's exact
block average when ``p.image_size`` divides ``H`` (:mod:`eqhand.data.resize`). For right hands
(the default handedness) that is ``p.model(x)``. The output is ``(B, N, 3)`` root-relative
camera-frame mm with the faces ``p.mesh.faces``; the joints are ``p.regressor`` of each mesh
(``None`` when no regressor fits the mesh: ``p.regressor_note`` says why).

**The handedness scheme.** The model is a right-hand model; :func:`predict_hand` answers for
either hand, ``f_hand(x, left) = M f(flip(x))``, ``f_hand(x, right) = f(x)``
(:mod:`eqhand.hand.handedness`). Which hand each image shows comes from ``p.handedness``, a
:data:`Handedness` callable ``(B, 3, S, S) images -> (B,) bool is_left``: :class:`FixedHand` for
``--hand right|left``; a classifier plugs in at the same place.

The checkpoint's ``model_config`` (``{"name", "preset", "overrides"}``; ``"preset"`` is the model
size) is rebuilt through the blueprint (:func:`eqhand.registry.build_model` by default); a
checkpoint trained on another mesh topology is refused (:class:`eqhand.checkpoint.CheckpointMismatch`).
No training code is imported.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from eqhand import checkpoint as ckpt_io
from eqhand.blueprint import Blueprint, resolve
from eqhand.data.resize import resize_images
from eqhand.distributed import default_device
from eqhand.errors import UsageError
from eqhand.hand.handedness import HAND_NAMES
from eqhand.hand.joints import JointRegressor, regressor_for_checkpoint
from eqhand.hand.mesh import Mesh

__all__ = ["FixedHand", "Handedness", "Prediction", "Predictor", "load_predictor", "model_from_checkpoint",
           "predict_hand"]

#: Which hand each image of a batch shows: ``(B, 3, S, S)`` model-size images -> ``(B,)`` bool, True for left.
Handedness = Callable[[torch.Tensor], torch.Tensor]


class FixedHand:
    """The :data:`Handedness` of images that all show one hand, ``name`` (``"right"`` or ``"left"``)."""

    def __init__(self, name: str) -> None:
        if name not in HAND_NAMES:
            raise UsageError(f"hand {name!r} is not a hand", expected=f"one of {list(HAND_NAMES)} (which hand the "
                             f"images show)", fix="e.g. --hand right")
        self.name = name

    def __call__(self, images: torch.Tensor) -> torch.Tensor:
        return torch.full((images.shape[0],), self.name == "left", dtype=torch.bool, device=images.device)

    def __repr__(self) -> str:
        return f"FixedHand({self.name!r})"


def predict_hand(model: nn.Module, images: torch.Tensor, is_left) -> torch.Tensor:
    """``f_hand(x, h)`` of :mod:`eqhand.hand.handedness`: a right-hand ``model`` answering for either hand.

    ``images (B, 3, H, W)``, ``is_left`` a bool, or ``(B,)`` bools; returns ``(B, N, 3)``: left
    hands' images are flipped before ``model`` and their outputs mirrored after it.
    """
    left = torch.as_tensor(is_left, dtype=torch.bool, device=images.device).reshape(-1)
    if left.numel() == 1 and images.shape[0] != 1:
        left = left.expand(images.shape[0])
    if left.shape[0] != images.shape[0]:
        raise ValueError(f"predict_hand: {images.shape[0]} images but {left.shape[0]} handedness flags")
    x = torch.where(left[:, None, None, None], torch.flip(images, dims=(-1,)), images)
    out = model(x)
    sign = torch.where(left, -1.0, 1.0).to(out.dtype)
    return torch.cat([out[..., :1] * sign[:, None, None], out[..., 1:]], dim=-1)


def model_from_checkpoint(checkpoint: str | os.PathLike | Mapping[str, Any], *, device: torch.device | str | None = None,
                          blueprint: Blueprint | None = None) -> tuple[nn.Module, dict[str, Any]]:
    """Rebuild the model a checkpoint describes (``blueprint.build``), load its weights, put it in eval mode.

    A checkpoint trained on another mesh than ``blueprint.mesh`` (default: the hand template) is
    refused (:class:`eqhand.checkpoint.CheckpointMismatch`).
    """
    bp = resolve(blueprint)
    ck = dict(checkpoint) if isinstance(checkpoint, Mapping) else ckpt_io.load_checkpoint(checkpoint)
    model = bp.build(ck["model_config"])
    ckpt_io.restore(ck, model, topology_hash=bp.mesh.topology_hash, model_config=ck["model_config"], restore_rng=False)
    dev = torch.device(device) if device is not None else default_device()
    return model.to(dev).eval(), ck


@dataclass(frozen=True)
class Prediction:
    """A batch's answer: ``vertices (B, N, 3)`` float32 mm, ``is_left (B,)`` bool and ``joints (B, 21, 3)``
    float64 mm (``None`` without a regressor), all on the CPU."""

    vertices: torch.Tensor
    is_left: torch.Tensor
    joints: torch.Tensor | None

    @property
    def hands(self) -> list[str]:
        """``"left"`` or ``"right"`` per image."""
        return [HAND_NAMES[int(b)] for b in self.is_left]


@dataclass
class Predictor:
    """A trained model ready for images (see the module docstring for the identity it keeps)."""

    model: nn.Module
    checkpoint: dict[str, Any]
    mesh: Mesh
    image_size: int
    camera: dict[str, float] | None
    regressor: JointRegressor | None = None
    regressor_note: str | None = None
    handedness: Handedness = FixedHand("right")

    @property
    def device(self) -> torch.device:
        for p in self.model.parameters():
            return p.device
        return torch.device("cpu")

    def preprocess(self, images: torch.Tensor) -> torch.Tensor:
        """``(B, 3, H, H)`` float in [0, 1] -> the model's input ``(B, 3, S, S)`` on its device."""
        return resize_images(images.to(self.device), self.image_size)

    @torch.no_grad()
    def predict(self, images: torch.Tensor) -> Prediction:
        """``(B, 3, H, H)`` images -> their :class:`Prediction` (meshes of the hand ``handedness`` names, joints)."""
        x = self.preprocess(images)
        left = torch.as_tensor(self.handedness(x), dtype=torch.bool, device=x.device).reshape(-1)
        vertices = predict_hand(self.model, x, left).float().cpu()
        # one mesh at a time: the joints of an image do not depend on the batch it came in
        joints = None if self.regressor is None else torch.stack([self.regressor(v.double()) for v in vertices])
        return Prediction(vertices=vertices, is_left=left.cpu(), joints=joints)

    def __call__(self, images: torch.Tensor) -> torch.Tensor:
        """``(B, 3, H, H)`` images -> ``(B, N, 3)`` float32 root-relative camera-frame meshes (mm), on the CPU."""
        return self.predict(images).vertices


def load_predictor(checkpoint: str | os.PathLike | Mapping[str, Any], *, device: torch.device | str | None = None,
                   blueprint: Blueprint | None = None, hand: str | Handedness = "right") -> Predictor:
    """The :class:`Predictor` of a checkpoint file, run directory or loaded checkpoint dict.

    ``hand``: ``"right"`` / ``"left"`` (:class:`FixedHand`) or a :data:`Handedness` callable.
    """
    handedness = FixedHand(hand) if isinstance(hand, str) else hand
    bp = resolve(blueprint)
    model, ck = model_from_checkpoint(checkpoint, device=device, blueprint=bp)
    try:
        regressor, note = regressor_for_checkpoint(ck, bp.mesh.n_vertices), None
    except ValueError as exc:  # a mesh of another topology: no joint regressor for it
        regressor, note = None, str(exc)
    return Predictor(model=model, checkpoint=ck, mesh=bp.mesh, image_size=int(ck["train_config"].get("image_size", 256)),
                     camera=ck.get("extra", {}).get("camera") or None, regressor=regressor, regressor_note=note,
                     handedness=handedness)
