"""The sample grid: a picture of 16 samples with their ground-truth mesh overlaid (PNG).

Each tile is a sample's image, enlarged to ``tile`` pixels, with the camera-facing edges of its
mesh (projected with the sample's ``K``) drawn as a thin translucent wireframe and its 21 joints
as a coloured skeleton (thumb red, index orange, middle green, ring blue, little violet). The
caption gives the hand index and its in-plane rotation. Samples are taken evenly spaced over the
dataset, so the picture is reproducible.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..hand.skeleton import BONES
from ..render import project_with_K
from .storage import atomic_write_bytes
from .errors import DataError

FINGER_COLOURS = ((230, 60, 60), (245, 150, 40), (70, 190, 80), (60, 130, 230), (170, 90, 220))


def _front_edges(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    volume = np.einsum("ij,ij->i", tri[:, 0], n).sum()
    facing = np.einsum("ij,ij->i", n, tri[:, 0])
    front = faces[(facing < 0) if volume > 0 else (facing > 0)]
    e = np.concatenate([front[:, [0, 1]], front[:, [1, 2]], front[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def draw_tile(sample: dict, faces: np.ndarray, tile: int = 256):
    """One tile (a PIL RGB image) for a sample dict (torch tensors or numpy arrays)."""
    from PIL import Image, ImageDraw

    def arr(x):
        return x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)

    image = arr(sample["image"])
    if image.ndim == 3 and image.shape[0] == 3:
        image = image.transpose(1, 2, 0)
    if image.dtype != np.uint8:
        image = np.clip(np.round(image * 255.0), 0, 255).astype(np.uint8)
    size = image.shape[0]
    scale = tile / size
    base = Image.fromarray(image).resize((tile, tile), Image.NEAREST if scale >= 2 else Image.BILINEAR)
    overlay = Image.new("RGBA", (tile, tile), (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    K = arr(sample["K"]).astype(np.float64)
    verts = arr(sample["vertices_cam"]).astype(np.float64)
    uv = (project_with_K(verts, K) + 0.5) * scale  # pixel centres -> PIL coordinates
    for a, b in _front_edges(verts, np.asarray(faces)):
        draw.line([tuple(uv[a]), tuple(uv[b])], fill=(255, 255, 255, 70), width=1)
    joints = arr(sample["joints3d"]).astype(np.float64) + arr(sample["root"]).astype(np.float64)
    j2 = (project_with_K(joints, K) + 0.5) * scale
    for parent, child in BONES:
        colour = FINGER_COLOURS[(child - 1) // 4]
        draw.line([tuple(j2[parent]), tuple(j2[child])], fill=colour + (230,), width=max(1, tile // 128))
    r = max(1.5, tile / 128)
    for j, (x, y) in enumerate(j2):
        colour = (255, 255, 255) if j == 0 else FINGER_COLOURS[(j - 1) // 4]
        draw.ellipse([x - r, y - r, x + r, y + r], fill=colour + (255,))
    label = f"#{int(sample['index'])}  {float(sample['rotation_deg']):+.0f} deg"
    draw.rectangle([0, 0, 7 * len(label) + 6, 14], fill=(0, 0, 0, 140))
    draw.text((3, 2), label, fill=(255, 255, 255, 255))
    return Image.alpha_composite(base.convert("RGBA"), overlay).convert("RGB")


def make_grid(dataset, out: str | os.PathLike, faces: np.ndarray | None = None, n: int = 16,
              columns: int = 4, tile: int = 256) -> Path:
    """Write a grid PNG of ``n`` samples of ``dataset`` to ``out`` (atomically); returns the path.

    ``faces``: the mesh faces (default: the dataset's ``faces`` attribute, else the template's).
    """
    from PIL import Image

    if len(dataset) == 0:
        raise DataError("make_grid: the dataset is empty")
    if faces is None:
        faces = getattr(dataset, "faces", None)
    if faces is None:
        from ..hand import template

        faces = template().faces
    n = min(int(n), len(dataset))
    picks = np.unique(np.linspace(0, len(dataset) - 1, n).round().astype(int))
    tiles = [draw_tile(dataset[int(i)], faces, tile) for i in picks]
    rows = (len(tiles) + columns - 1) // columns
    canvas = Image.new("RGB", (columns * tile, rows * tile), (20, 20, 20))
    for k, t in enumerate(tiles):
        canvas.paste(t, ((k % columns) * tile, (k // columns) * tile))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    canvas.save(buf, format="PNG")
    atomic_write_bytes(out, buf.getvalue())
    return out
