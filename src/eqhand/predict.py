"""``eqhand predict IMAGE... -o OUT``: a mesh per image (PLY / OBJ / GLB) and an overlay PNG.

Each image is read with Pillow and brought to what the model was trained on, with a notice for
every change: the EXIF orientation is applied, palette / greyscale / 16-bit / CMYK images become
RGB, an alpha channel is composited over black, a non-square image is centre-cropped to a square,
and the square is resized to the checkpoint's ``image_size`` (block averaging for an integer factor, as
the training data loader does, else Lanczos). The tensor is
``(1, 3, S, S)`` float32 in [0, 1].

The mesh written is the model's output: 954 vertices ``(954, 3)`` in millimetres, root-relative,
camera axes (x right, y down, z forward; docs/CONVENTIONS.md), with the template's faces. Because
the model predicts a root-relative mesh and no camera, the overlay places the mesh's centroid on
the optical axis at the training data's mean depth with its mean focal length (both stored in the
checkpoint): it shows shape and in-plane orientation, not the absolute position. Rotating the input
by 90 degrees rotates the overlay with it (the overlay camera is centred).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from eqhand.checkpoint import temp_file

__all__ = ["NotAnImage", "load_image", "overlay", "export_mesh", "predict_files", "MESH_FORMATS"]

MESH_FORMATS = ("ply", "obj", "glb")
_DEFAULT_CAMERA = {"fx_over_width": 1.2, "centroid_depth_mm": 400.0}


class NotAnImage(ValueError):
    """A file given to ``eqhand predict`` is not an image Pillow can read."""


def load_image(path: str | os.PathLike, size: int) -> tuple[torch.Tensor, Any, list[str]]:
    """Read ``path`` as RGB, centre-crop to a square, resize to ``size``.

    Returns ``(tensor (3, size, size) float32 in [0, 1], the square RGB PIL image before resizing,
    notices)``; raises :class:`NotAnImage` for a file that is not an image.
    """
    from PIL import Image, ImageOps, UnidentifiedImageError

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"image not found: {path}")
    if path.is_dir():
        raise NotAnImage(f"{path} is a directory; give image files (PNG, JPEG, BMP, TIFF, WebP, GIF)")
    notices: list[str] = []
    try:
        with Image.open(path) as opened:
            frames = getattr(opened, "n_frames", 1)
            opened.seek(0)
            opened.load()
            orientation = opened.getexif().get(0x0112, 1)
            img = opened.copy()
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise NotAnImage(
            f"{path} is not an image file Pillow can read ({type(exc).__name__}: {exc}); give a PNG, JPEG, BMP, "
            f"TIFF, WebP or GIF image"
        ) from None
    if frames > 1:
        notices.append(f"{frames} frames: using the first")
    if orientation not in (None, 1):
        img = ImageOps.exif_transpose(img)
        notices.append(f"applied the EXIF orientation (tag {orientation})")
    img = _to_rgb(img, notices)
    w, h = img.size
    if w != h:
        s = min(w, h)
        left, top = (w - s) // 2, (h - s) // 2
        img = img.crop((left, top, left + s, top + s))
        notices.append(f"{w}x{h} is not square: centre-cropped to {s}x{s}")
    square = img
    n = img.size[0]
    if n != size:
        notices.append(f"resized {n}x{n} to {size}x{size} (the model's input size)")
    if n > size and n % size == 0:
        # an integer factor: exact block averaging of the 8-bit pixels, as the training data loader does
        k = n // size
        arr = np.asarray(img, dtype=np.float64).reshape(size, k, size, k, 3).mean(axis=(1, 3)) / 255.0
    else:
        if n != size:
            img = img.resize((size, size), Image.Resampling.LANCZOS if n > size else Image.Resampling.BILINEAR)
        arr = np.asarray(img, dtype=np.float64) / 255.0
    return torch.from_numpy(arr.astype(np.float32)).permute(2, 0, 1).contiguous(), square, notices


def _to_rgb(img: Any, notices: list[str]) -> Any:
    from PIL import Image

    mode = img.mode
    if mode == "RGB":
        return img
    if mode in ("I", "I;16", "I;16B", "I;16L", "F"):
        a = np.asarray(img, dtype=np.float64)
        hi = a.max() if a.size and a.max() > 0 else 1.0
        a8 = np.clip(a / hi * 255.0 + 0.5, 0, 255).astype(np.uint8)
        notices.append(f"{mode} (high bit depth greyscale) image: scaled by its maximum and converted to RGB")
        return Image.fromarray(a8, mode="L").convert("RGB")
    if mode == "P" and "transparency" in img.info:
        img = img.convert("RGBA")
        mode = "RGBA(P)"
    if img.mode in ("RGBA", "LA", "PA", "RGBa", "La"):
        rgba = img.convert("RGBA")
        black = Image.new("RGBA", rgba.size, (0, 0, 0, 255))
        notices.append(f"{mode} image with alpha: composited over black and converted to RGB")
        return Image.alpha_composite(black, rgba).convert("RGB")
    notices.append(f"{mode} image converted to RGB")
    return img.convert("RGB")


def overlay(image: Any, vertices: torch.Tensor | np.ndarray, faces: torch.Tensor | np.ndarray,
            camera: dict[str, float] | None = None, alpha: float = 0.6, supersample: int = 4) -> Any:
    """The mesh drawn over ``image`` (a square RGB PIL image): shaded triangles, far to near.

    ``vertices``: ``(N, 3)`` root-relative camera-frame mm. The mesh's centroid is placed at
    ``(0, 0, centroid_depth_mm)`` and projected with ``fx = fy = fx_over_width * width`` and the
    principal point at the image centre ``((W-1)/2, (H-1)/2)``. Triangles are drawn at
    ``supersample`` times the resolution and box-filtered down (antialiasing; it also makes the
    overlay of a mesh turned by ``Rz(-90deg)`` the 90-degree rotation of the overlay, up to edge pixels).
    """
    from PIL import Image, ImageDraw

    cam = {**_DEFAULT_CAMERA, **(camera or {})}
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    w, h = image.size
    v = v - v.mean(0) + np.array([0.0, 0.0, cam["centroid_depth_mm"]])
    z = np.maximum(v[:, 2], 1e-3)
    fx = cam["fx_over_width"] * w
    uv = np.stack([fx * v[:, 0] / z + (w - 1) / 2, fx * v[:, 1] / z + (h - 1) / 2], axis=1)
    tri = v[f]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    view = -tri.mean(1)
    shade = np.abs((normal * view).sum(1)) / (np.linalg.norm(normal, axis=1) * np.linalg.norm(view, axis=1) + 1e-12)
    order = np.argsort(-tri[:, :, 2].mean(1))  # far to near (painter's algorithm)
    ss = max(1, int(supersample))
    uv = (uv + 0.5) * ss - 0.5  # pixel centres of the supersampled grid
    layer = Image.new("RGBA", (w * ss, h * ss), (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    a = int(round(255 * alpha))
    for i in order:
        c = int(60 + 180 * shade[i])
        pts = [(float(x), float(y)) for x, y in uv[f[i]]]
        draw.polygon(pts, fill=(c, int(c * 0.8), int(c * 0.65), a))
    if ss > 1:
        layer = layer.resize((w, h), Image.Resampling.BOX)
    return Image.alpha_composite(image.convert("RGBA"), layer).convert("RGB")


def export_mesh(vertices: torch.Tensor | np.ndarray, faces: torch.Tensor | np.ndarray, path: str | os.PathLike) -> Path:
    """Write the mesh with trimesh (format from the suffix: .ply, .obj, .glb), atomically."""
    import trimesh

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in MESH_FORMATS:
        raise ValueError(f"unknown mesh format {path.suffix!r}; choose one of {['.' + m for m in MESH_FORMATS]}")
    mesh = trimesh.Trimesh(vertices=np.asarray(vertices, dtype=np.float64), faces=np.asarray(faces, dtype=np.int64),
                           process=False)
    data = mesh.export(file_type=fmt)
    if isinstance(data, str):
        data = data.encode()
    fd, tmp = temp_file(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)
    return path


def _unique_stem(path: Path, used: set[str]) -> str:
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", path.stem) or "image"
    out, n = stem, 1
    while out in used:
        n += 1
        out = f"{stem}_{n}"
    used.add(out)
    return out


def predict_files(checkpoint: str | os.PathLike, images: Sequence[str | os.PathLike], out_dir: str | os.PathLike, *,
                  formats: Iterable[str] = MESH_FORMATS, with_overlay: bool = True, device: str | None = None,
                  model_fn: Callable | None = None, topology_hash: str | None = None,
                  faces: torch.Tensor | None = None, log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """Predict a mesh for each image; returns one record per image (paths written, notices).

    All images are checked first, so a non-image fails before anything is written.
    """
    from eqhand.train import model_from_checkpoint, template_info

    formats = [f.lower().lstrip(".") for f in formats]
    bad = [f for f in formats if f not in MESH_FORMATS]
    if bad:
        raise ValueError(f"unknown mesh formats {bad}; choose from {list(MESH_FORMATS)}")
    if not images:
        raise ValueError("eqhand predict: give at least one image file")
    if faces is None or topology_hash is None:
        info = template_info()
        faces = info["faces"] if faces is None else faces
        topology_hash = info["topology_hash"] if topology_hash is None else topology_hash
    model, ck = model_from_checkpoint(checkpoint, device=device, model_fn=model_fn, topology_hash=topology_hash)
    size = int(ck["train_config"].get("image_size", 256))
    loaded = [(Path(p), *load_image(p, size)) for p in images]
    camera = ck.get("extra", {}).get("camera") or None
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dev = next(model.parameters()).device
    used: set[str] = set()
    records = []
    for path, tensor, square, notices in loaded:
        for n in notices:
            log(f"{path}: {n}")
        with torch.no_grad():
            verts = model(tensor[None].to(dev))[0].float().cpu()
        stem = _unique_stem(path, used)
        rec: dict[str, Any] = {"image": str(path), "notices": notices, "meshes": []}
        for fmt in formats:
            rec["meshes"].append(str(export_mesh(verts, faces, out / f"{stem}.{fmt}")))
        if with_overlay:
            shown = square if square.size[0] >= 256 else square.resize((256, 256))
            img = overlay(shown, verts, faces, camera)
            p = out / f"{stem}_overlay.png"
            fd, tmp = temp_file(prefix=f".{p.name}.", suffix=".png", dir=out)
            os.close(fd)
            img.save(tmp, format="PNG")
            os.replace(tmp, p)
            rec["overlay"] = str(p)
        rec["vertices_shape"] = list(verts.shape)
        records.append(rec)
        log(f"{path}: wrote {', '.join(Path(m).name for m in rec['meshes'])}"
            + (f" and {Path(rec['overlay']).name}" if with_overlay else ""))
    if camera is None and with_overlay:
        log("note: the checkpoint records no camera statistics; the overlay used a default camera")
    return records
