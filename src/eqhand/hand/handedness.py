r"""Left and right hands: the mirror ``M = diag(-1, 1, 1)`` and the right-hand model around it.

The procedural hand (and the model) is a **right** hand. A left hand is its mirror image: every
point ``p -> M p`` (camera frame, ``x -> -x``), and every face's winding reversed (``(a, b, c) ->
(a, c, b)``) so that the normals still point outward. With a centred principal point
(``c = (S - 1) / 2``) the pinhole projection commutes with the mirror,
``u(M p) = -f x / z + c = (S - 1) - u(p)``, so the image of a mirrored scene is the image flipped
left-right (column ``j -> S - 1 - j``), to rounding (:meth:`eqhand.render.Scene.mirrored`).

**The handedness scheme.** A model ``f`` trained on right hands answers for either hand
(:func:`eqhand.inference.predict_hand` runs it):

.. math:: f_{\mathrm{hand}}(x, \mathrm{left}) = M\, f(\mathrm{flip}(x)), \qquad
          f_{\mathrm{hand}}(x, \mathrm{right}) = f(x),

which satisfies the mirror identity exactly (bit for bit, since ``flip`` is an exact permutation
and ``M`` an exact sign change):

.. math:: f_{\mathrm{hand}}(\mathrm{flip}(x), \lnot h) = M\, f_{\mathrm{hand}}(x, h).

Training and evaluation use the same map on the data (:func:`to_right_hand`): a left sample's
image is flipped and its meshes and joints mirrored, giving a right-hand sample; the metrics are
unchanged by it (distances are invariant under ``M``, and ``M R M`` is again a proper rotation,
so the Procrustes-aligned metrics are too).

:func:`chirality` tells the hand from its 21 joints alone (a rotation-invariant, mirror-odd
triple product), for data that carries no flag.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

__all__ = [
    "MIRROR", "chirality", "is_left_of", "mirror_faces", "mirror_image", "mirror_points",
    "to_right_hand", "batch_to_right_hand", "HAND_NAMES",
]

MIRROR = np.diag([-1.0, 1.0, 1.0])
"""``M = diag(-1, 1, 1)``: the camera-frame mirror (``x -> -x``), ``M = M^T = M^-1``, ``det M = -1``."""

HAND_NAMES = ("right", "left")

_POINT_KEYS = ("vertices", "vertices_cam", "joints3d", "root")


def mirror_points(points):
    """``p -> M p`` on ``(..., 3)`` arrays or tensors (exact: a sign change of x)."""
    if isinstance(points, torch.Tensor):
        return points * torch.tensor([-1.0, 1.0, 1.0], dtype=points.dtype, device=points.device)
    p = np.array(points, copy=True)
    p[..., 0] = -p[..., 0]
    return p


def mirror_faces(faces: np.ndarray) -> np.ndarray:
    """Faces with the winding reversed (``(a, b, c) -> (a, c, b)``): outward normals of the mirrored mesh."""
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"mirror_faces: expected faces of shape (F, 3), got {f.shape}")
    return np.ascontiguousarray(f[:, [0, 2, 1]])


def mirror_image(image, channels_last: bool = False):
    """The image flipped left-right: ``(..., H, W)`` (or ``(H, W, C)`` with ``channels_last``)."""
    axis = -2 if channels_last else -1
    if isinstance(image, torch.Tensor):
        return torch.flip(image, dims=(axis,))
    return np.ascontiguousarray(np.flip(np.asarray(image), axis=axis))


def chirality(joints) -> np.ndarray:
    r"""``+1`` for a right hand, ``-1`` for a left one, from joints ``(..., 21, 3)`` (any frame, any rotation).

    The sign of ``-det[u, w, t]`` with ``u`` = middle MCP - wrist (along the palm), ``w`` = index
    MCP - little MCP (across the knuckles; ``u x w`` is the normal out of the back of a right
    hand) and ``t`` = thumb MCP + thumb IP - 2 wrist: the thumb opposes on the palm side. Invariant
    under rotations, odd under the mirror: ``chirality(J M) = -chirality(J)``. On 1500 procedural
    poses the thumb's offset from the palm plane ranges over -53..-7 mm (never near 0).
    """
    j = np.asarray(joints, dtype=np.float64)
    if j.shape[-2:] != (21, 3):
        raise ValueError(f"chirality: expected joints of shape (..., 21, 3), got {j.shape}")
    u = j[..., 9, :] - j[..., 0, :]
    w = j[..., 5, :] - j[..., 17, :]
    t = j[..., 2, :] + j[..., 3, :] - 2.0 * j[..., 0, :]
    det = np.einsum("...i,...i->...", np.cross(u, w), t)
    return np.where(det <= 0, 1, -1)


def is_left_of(sample: Mapping[str, Any]) -> bool:
    """The sample's ``is_left`` flag, or (for data without one) :func:`chirality` of its ``joints3d``."""
    if "is_left" in sample:
        return bool(torch.as_tensor(sample["is_left"]).item() if isinstance(sample["is_left"], torch.Tensor)
                    else sample["is_left"])
    if "joints3d" in sample:
        j = sample["joints3d"]
        j = j.detach().cpu().numpy() if isinstance(j, torch.Tensor) else j
        return bool(chirality(j) < 0)
    raise KeyError("is_left_of: the sample has neither an 'is_left' flag nor 'joints3d' to tell the hand from")


def to_right_hand(sample: Mapping[str, Any]) -> dict[str, Any]:
    """A torch sample dict as a right hand: left samples get the image (and mask) flipped, points mirrored.

    ``joints2d`` (pixels) is mirrored about the centre column (``u -> W - 1 - u``); ``K`` is left
    as it is (it is symmetric about the centre for the centred cameras this is exact for).
    The result carries ``is_left`` (the original hand) and ``mirrored`` (whether it was flipped).
    """
    s = dict(sample)
    left = is_left_of(s)
    s["is_left"] = left
    s["mirrored"] = left
    if not left:
        return s
    if "image" in s:
        s["image"] = mirror_image(torch.as_tensor(s["image"]))
    if "mask" in s:
        s["mask"] = torch.flip(torch.as_tensor(s["mask"]), dims=(-1,))
    for key in _POINT_KEYS:
        if key in s and s[key] is not None:
            s[key] = mirror_points(torch.as_tensor(s[key]))
    if "joints2d" in s and "image" in s:
        uv = torch.as_tensor(s["joints2d"]).clone()
        uv[..., 0] = (s["image"].shape[-1] - 1) - uv[..., 0]
        s["joints2d"] = uv
    return s


def batch_to_right_hand(batch: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`to_right_hand` on a collated batch (``image (B, 3, H, W)``, points ``(B, n, 3)``).

    Which samples are left: ``batch["is_left"]``, else the chirality of ``batch["joints3d"]``, else
    none. A batch without left hands is returned as it is (the same tensors); otherwise a new dict
    whose ``is_left`` is all False.
    """
    b = dict(batch)
    if "is_left" in b:
        left = torch.as_tensor(b["is_left"], dtype=torch.bool)
    elif "joints3d" in b:
        left = torch.from_numpy(chirality(b["joints3d"].detach().cpu().double().numpy()) < 0)
    else:
        return b
    if not bool(left.any()):
        return b
    dev = b["image"].device
    m = left.to(dev)
    b["image"] = torch.where(m[:, None, None, None], torch.flip(b["image"], dims=(-1,)), b["image"])
    for key in _POINT_KEYS:
        if key in b:
            x = b[key]
            sign = torch.where(left.to(x.device), -1.0, 1.0).to(x.dtype)
            b[key] = torch.cat([x[..., :1] * sign.reshape(-1, *([1] * (x.ndim - 1))), x[..., 1:]], dim=-1)
    b["is_left"] = torch.zeros_like(left)
    return b
