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

**Joints and handedness.** ``STEM_joints.json`` holds the 21 joints (mm, the mesh's frame, order
of :mod:`eqhand.hand.skeleton`) regressed from the mesh by the regressor saved with the model
(:func:`eqhand.hand.joints.regressor_for_checkpoint`), their pixel positions on the overlay, and the
hand. The model is a right-hand model: for ``hand="left"`` (``--hand left``) the image is flipped,
predicted, and the mesh mirrored back (:func:`eqhand.inference.predict_hand`), so a
mirrored photo with the other hand flag gives the mirrored mesh exactly. The overlay draws the
skeleton over the mesh.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from eqcheck.util.atomic import atomic_open, atomic_write_bytes, atomic_write_text
from eqhand.blueprint import Blueprint
from eqhand.data.resize import block_average_uint8
from eqhand.errors import EqhandError, ResourceLimitError, UsageError
from eqhand.hand.skeleton import BONES, JOINT_NAMES
from eqhand.inference import FixedHand, Handedness, load_predictor
from eqhand.outputs import OutputFolder
from eqhand.pixels import check_finite, check_not_constant
from eqhand.render.overlay import DEFAULT_CAMERA, MAX_OVERLAY_PX, overlay_image, overlay_size

__all__ = ["NotAnImage", "DEFAULT_MAX_PIXELS", "check_image_header", "read_square", "load_image", "overlay", "draw_joints", "export_mesh", "predict_files", "MESH_FORMATS"]

MESH_FORMATS = ("ply", "obj", "glb")


class NotAnImage(EqhandError, ValueError):
    """A file given to ``eqhand predict`` is not an image Pillow can read."""


#: Images with more pixels than this are refused unless ``max_pixels`` (``--max-pixels``) allows them.
DEFAULT_MAX_PIXELS = 40_000_000


def load_image(path: str | os.PathLike, size: int, max_pixels: int | None = None,
               allow_nonfinite: bool = False) -> tuple[torch.Tensor, Any, list[str]]:
    """Read ``path`` as RGB, centre-crop to a square, resize to ``size``.

    Returns ``(tensor (3, size, size) float32 in [0, 1], the square RGB PIL image, reduced to at most
    :data:`eqhand.render.overlay.MAX_OVERLAY_PX` a side, notices)``; raises :class:`NotAnImage` for a
    file that is not an image and :class:`eqhand.errors.ResourceLimitError` for one with more than
    ``max_pixels`` (default :data:`DEFAULT_MAX_PIXELS`) pixels, before decoding it, and
    :class:`eqhand.pixels.BadPixels` for non-finite or one-valued pixels unless ``allow_nonfinite``.
    """
    from PIL import Image

    img, notices = read_square(path, max_pixels, allow_nonfinite)
    square = img if img.size[0] <= MAX_OVERLAY_PX else img.resize((MAX_OVERLAY_PX, MAX_OVERLAY_PX),
                                                                   Image.Resampling.BOX)
    n = img.size[0]
    if n != size:
        notices.append(f"resized {n}x{n} to {size}x{size} (the model's input size)")
    if n > size and n % size == 0:
        # an integer factor: exact block averaging of the 8-bit pixels, as the training data loader does
        arr = block_average_uint8(np.asarray(img, dtype=np.uint8), size)
    else:
        if n != size:
            img = img.resize((size, size), Image.Resampling.LANCZOS if n > size else Image.Resampling.BILINEAR)
        arr = np.asarray(img, dtype=np.float64) / 255.0
    return torch.from_numpy(arr.astype(np.float32)).permute(2, 0, 1).contiguous(), square, notices


def check_image_header(path: str | os.PathLike, max_pixels: int | None = None) -> tuple[int, int]:
    """``(width, height)`` from the file's header, without decoding the pixels; the errors of
    :func:`load_image` for a missing file, a folder, a non-image or too many pixels."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"image not found: {path}")
    if path.is_dir():
        raise NotAnImage(f"{path} is a directory; give image files (PNG, JPEG, BMP, TIFF, WebP, GIF)")
    limit = DEFAULT_MAX_PIXELS if max_pixels is None else int(max_pixels)
    try:
        with warnings.catch_warnings():  # read_square reports Pillow's warnings as notices
            warnings.simplefilter("ignore")
            with Image.open(path) as opened:
                w, h = opened.size
    except Image.DecompressionBombError as exc:
        raise ResourceLimitError(f"{path}: {exc}", fix="shrink the image") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError, EOFError) as exc:
        raise NotAnImage(f"{path} is not an image file Pillow can read ({type(exc).__name__}: {exc}); give a PNG, "
                         f"JPEG, BMP, TIFF, WebP or GIF image") from None
    if w * h > limit:
        raise ResourceLimitError(f"{path} is {w}x{h} ({w * h / 1e6:.1f} megapixels), more than the limit of "
                                 f"{limit / 1e6:.1f} megapixels", fix=f"shrink it, or allow it with --max-pixels {w * h}")
    return w, h


def read_square(path: str | os.PathLike, max_pixels: int | None = None,
                allow_nonfinite: bool = False) -> tuple[Any, list[str]]:
    """``path`` as a square RGB PIL image at its own resolution (EXIF orientation applied, converted,
    centre-cropped) and the notices of those changes; see :func:`load_image` for the errors."""
    from PIL import Image, ImageOps, UnidentifiedImageError

    path = Path(path)
    check_image_header(path, max_pixels)
    notices: list[str] = []
    try:
        with warnings.catch_warnings(record=True) as warned, Image.open(path) as opened:
            warnings.simplefilter("always")  # e.g. "Corrupt EXIF data": a notice, not a crash
            if opened.format == "PNG" and opened.mode in ("RGB", "RGBA") and any(
                    ";16" in str(t.args) for t in opened.tile if t.args):
                notices.append(f"{opened.mode} PNG with 16 bits per channel: read at 8 bits per channel")
            frames = getattr(opened, "n_frames", 1)
            opened.seek(0)
            opened.load()
            orientation = opened.getexif().get(0x0112, 1)
            img = opened.copy()
    except Image.DecompressionBombError as exc:
        raise ResourceLimitError(f"{path}: {exc}", fix="shrink the image") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError, EOFError) as exc:
        raise NotAnImage(
            f"{path} is not an image file Pillow can read ({type(exc).__name__}: {exc}); give a PNG, JPEG, BMP, "
            f"TIFF, WebP or GIF image"
        ) from None
    notices.extend(f"Pillow: {w.message}" for w in warned if not issubclass(w.category, DeprecationWarning))
    if frames > 1:
        notices.append(f"{frames} frames: using the first")
    if orientation not in (None, 1):
        img = ImageOps.exif_transpose(img)
        notices.append(f"applied the EXIF orientation (tag {orientation})")
    img = _to_rgb(img, notices, path, allow_nonfinite)
    w, h = img.size
    if w != h:
        s = min(w, h)
        left, top = (w - s) // 2, (h - s) // 2
        img = img.crop((left, top, left + s, top + s))
        notices.append(f"{w}x{h} is not square: centre-cropped to {s}x{s}")
    notices.extend(check_not_constant(np.asarray(img), path, allow=allow_nonfinite))
    return img, notices


def _to_rgb(img: Any, notices: list[str], path: Any = "the image", allow_nonfinite: bool = False) -> Any:
    from PIL import Image

    mode = img.mode
    if mode == "RGB":
        return img
    if mode in ("I", "I;16", "I;16B", "I;16L", "F"):
        a, replaced = check_finite(np.asarray(img, dtype=np.float64), path, allow=allow_nonfinite)
        notices.extend(replaced)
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
            camera: dict[str, float] | None = None, alpha: float = 0.6) -> Any:
    """The mesh drawn over ``image`` (a square RGB PIL image) as a PIL image of at most
    :data:`eqhand.render.overlay.MAX_OVERLAY_PX` a side: :func:`eqhand.render.overlay.overlay_image`
    (z-buffered, shaded, antialiased; rotating the mesh by ``Rz(-90deg)`` rotates the overlay by 90
    degrees exactly). ``vertices``: ``(N, 3)`` root-relative camera-frame mm."""
    from PIL import Image

    side = overlay_size(image.size[0])
    if image.size != (side, side):
        image = image.resize((side, side), Image.Resampling.BOX if image.size[0] > side else Image.Resampling.BILINEAR)
    arr = overlay_image(np.asarray(image.convert("RGB")), np.asarray(vertices, dtype=np.float64),
                        np.asarray(faces, dtype=np.int64), camera, alpha=alpha)
    return Image.fromarray(arr, mode="RGB")


def overlay_pixels(points: np.ndarray, vertices: np.ndarray, side: int, camera: dict[str, float] | None) -> np.ndarray:
    """``(u, v)`` of ``points (n, 3)`` in the overlay of ``side`` pixels (its camera: the mesh centroid
    on the optical axis at ``centroid_depth_mm``, ``f = fx_over_width * side``, centred)."""
    cam = {**DEFAULT_CAMERA, **(camera or {})}
    p = np.asarray(points, np.float64) - np.asarray(vertices, np.float64).mean(0)
    p[:, 2] += float(cam["centroid_depth_mm"])
    f, c = float(cam["fx_over_width"]) * side, (side - 1) / 2.0
    return np.stack([f * p[:, 0] / p[:, 2] + c, f * p[:, 1] / p[:, 2] + c], axis=1)


def draw_joints(image: Any, uv: np.ndarray) -> Any:
    """The 20 bones and 21 joints at ``uv (21, 2)`` drawn on a PIL image (a copy)."""
    from PIL import ImageDraw

    img = image.copy()
    d = ImageDraw.Draw(img)
    w = max(1, img.size[0] // 200)
    colours = [(255, 255, 255), (255, 80, 80), (255, 200, 0), (60, 220, 60), (0, 180, 255), (200, 90, 255)]
    for a, b in BONES:
        d.line([tuple(uv[a]), tuple(uv[b])], fill=colours[1 + (b - 1) // 4], width=w)
    for k, (u, v) in enumerate(uv):
        r = 2 * w
        d.ellipse([u - r, v - r, u + r, v + r], fill=colours[0 if k == 0 else 1 + (k - 1) // 4])
    return img


def export_mesh(vertices: torch.Tensor | np.ndarray, faces: torch.Tensor | np.ndarray, path: str | os.PathLike) -> Path:
    """Write the mesh with trimesh (format from the suffix: .ply, .obj, .glb), atomically."""
    import trimesh

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in MESH_FORMATS:
        raise UsageError(f"unknown mesh format {path.suffix!r}", expected=f"one of {['.' + m for m in MESH_FORMATS]}",
                         fix="name the file with one of those suffixes")
    mesh = trimesh.Trimesh(vertices=np.asarray(vertices, dtype=np.float64), faces=np.asarray(faces, dtype=np.int64),
                           process=False)
    data = mesh.export(file_type=fmt)
    if isinstance(data, str):
        data = data.encode()
    atomic_write_bytes(path, data)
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
                  blueprint: Blueprint | None = None, log: Callable[[str], None] = print,
                  max_pixels: int | None = None, batch_size: int = 8, force: bool = False,
                  hand: str | Handedness = "right", allow_nonfinite: bool = False) -> list[dict[str, Any]]:
    """Predict a mesh for each image; returns one record per image (paths written, notices).

    All images are checked first (decoded once, then kept at the model's size and, for the overlay,
    at most :data:`eqhand.render.overlay.MAX_OVERLAY_PX` a side), so a non-image, an image over
    ``max_pixels`` or an output that would replace a file eqhand did not write
    (:class:`eqhand.outputs.OutputFolder`; ``force`` allows it) fails before anything is written.
    Then the :class:`eqhand.inference.Predictor` runs on ``batch_size`` images at a time and each
    answer is written. ``hand``: ``"auto"`` (the left/right classifier decides per image,
    :class:`eqhand.handedness_classifier.ClassifiedHand`; its side and confidence are printed and written
    to the joints JSON), ``"right"``, ``"left"`` or a :data:`eqhand.inference.Handedness`.
    """
    formats = _check_arguments(images, formats, batch_size)
    handedness = _handedness(hand)  # an unknown hand name, or missing classifier weights: refused here
    folder = OutputFolder(out_dir, "predict", force=force)  # a bad -o fails before the model is loaded
    for p in images:  # so do a missing file, a non-image and one over the pixel limit (header only)
        check_image_header(p, max_pixels)
    used: set[str] = set()
    stems = [_unique_stem(Path(p), used) for p in images]
    folder.claim([f"{st}.{fmt}" for st in stems for fmt in formats]  # and a file eqhand did not write
                 + [f"{st}_joints.json" for st in stems]
                 + ([f"{st}_overlay.png" for st in stems] if with_overlay else []))
    predictor = load_predictor(checkpoint, device=device, blueprint=blueprint, hand=handedness)
    loaded = [(Path(p), *_checked_image(p, predictor.image_size, max_pixels, with_overlay, allow_nonfinite))
              for p in images]
    if predictor.regressor is None:
        log(f"note: no joints written ({predictor.regressor_note})")
    writer = _Writer(folder.path, formats, predictor.mesh.faces, predictor.camera, with_overlay, log)
    records = []
    for start in range(0, len(loaded), batch_size):
        batch = loaded[start:start + batch_size]
        answer = predictor.predict(torch.stack([t for _, t, _, _ in batch]))
        decided = list(getattr(handedness, "last", []))  # the classifier's decisions for this batch
        for i, ((path, _, square, notices), stem) in enumerate(zip(batch, stems[start:start + batch_size])):
            side = _side(answer.hands[i], decided[i] if decided else None)
            if decided:
                log(f"{path}: {side['hand']} hand (confidence {side['hand_confidence']:.3f}, from the image)")
            joints = None if answer.joints is None else {**side, "joints": answer.joints[i].numpy(),
                                                         "regressor": predictor.regressor.source}
            records.append(writer.write(path, notices, stem, answer.vertices[i], square, joints))
    if predictor.camera is None and with_overlay:
        log("note: the checkpoint records no camera statistics; the overlay used a default camera")
    return records


def _handedness(hand: str | Handedness) -> Handedness:
    """``"auto"``: the classifier; ``"right"`` / ``"left"``: :class:`eqhand.inference.FixedHand`; else ``hand``."""
    if hand == "auto":
        from eqhand.handedness_classifier import ClassifiedHand

        return ClassifiedHand()
    return FixedHand(hand) if isinstance(hand, str) else hand


def _side(hand: str, decision: Any) -> dict[str, Any]:
    """The joints JSON's hand fields: the side, and where it came from (with the classifier's confidence)."""
    if decision is None:
        return {"hand": hand, "hand_source": "given"}
    return {"hand": hand, "hand_source": "classifier", "hand_confidence": round(float(decision.confidence), 4)}


def _check_arguments(images: Sequence[Any], formats: Iterable[str], batch_size: int) -> list[str]:
    """The formats, normalised; a :class:`eqhand.errors.UsageError` for a bad argument."""
    formats = [f.lower().lstrip(".") for f in formats]
    bad = [f for f in formats if f not in MESH_FORMATS]
    if bad:
        raise UsageError(f"unknown mesh formats {bad}", expected=f"some of {list(MESH_FORMATS)}",
                         fix="e.g. --format ply")
    if not images:
        raise UsageError("eqhand predict: no image given", expected="at least one image file",
                         fix="e.g. eqhand predict CHECKPOINT photo.png -o out")
    if batch_size < 1:
        raise UsageError(f"batch size {batch_size}: out of range", expected="an integer >= 1", fix="e.g. --batch-size 8")
    return formats


def _checked_image(path: str | os.PathLike, size: int, max_pixels: int | None, with_overlay: bool,
                   allow_nonfinite: bool = False) -> tuple[torch.Tensor, Any, list[str]]:
    tensor, square, notices = load_image(path, size, max_pixels=max_pixels, allow_nonfinite=allow_nonfinite)
    return tensor, (square if with_overlay else None), notices


@dataclasses.dataclass
class _Writer:
    """Writes one image's answer into ``out``: its meshes, overlay and joints."""

    out: Path
    formats: list[str]
    faces: Any
    camera: dict | None
    with_overlay: bool
    log: Callable[[str], None]

    def write(self, path: Path, notices: list[str], stem: str, verts: torch.Tensor, square: Any,
              joints: dict[str, Any] | None) -> dict[str, Any]:
        """The meshes, the overlay (drawn over ``square``, the image at most 1024 px a side) and the joints."""
        for n in notices:
            self.log(f"{path}: {n}")
        rec: dict[str, Any] = {"image": str(path), "notices": notices, "meshes": []}
        for fmt in self.formats:
            rec["meshes"].append(str(export_mesh(verts, self.faces, self.out / f"{stem}.{fmt}")))
        if self.with_overlay:
            img = overlay(square, verts, self.faces, self.camera)
            if joints is not None:
                joints["overlay_uv"] = overlay_pixels(joints["joints"], verts.numpy(), img.size[0], self.camera)
                img = draw_joints(img, joints["overlay_uv"])
            p = self.out / f"{stem}_overlay.png"
            with atomic_open(p, "wb") as fh:
                img.save(fh, format="PNG")
            rec["overlay"] = str(p)
        rec["vertices_shape"] = list(verts.shape)
        if joints is not None:
            rec["joints"] = str(self._write_joints(path, stem, joints))
            rec["hand"] = joints["hand"]
        self.log(f"{path}: wrote {', '.join(Path(m).name for m in rec['meshes'])}"
                 + (f" and {Path(rec['overlay']).name}" if self.with_overlay else ""))
        return rec

    def _write_joints(self, path: Path, stem: str, joints: dict[str, Any]) -> Path:
        doc = {"image": str(path), "hand": joints["hand"], "hand_source": joints.get("hand_source", "given"),
               **({"hand_confidence": joints["hand_confidence"]} if "hand_confidence" in joints else {}), "units": "mm",
               "frame": "camera axes (x right, y down, z forward), root-relative like the mesh",
               "joint_names": list(JOINT_NAMES), "joints3d": np.round(joints["joints"], 4).tolist(),
               "regressor": joints["regressor"]}
        if "overlay_uv" in joints:
            doc["overlay_uv_px"] = np.round(joints["overlay_uv"], 3).tolist()
        p = self.out / f"{stem}_joints.json"
        atomic_write_text(p, json.dumps(doc, indent=1) + "\n")
        return p
