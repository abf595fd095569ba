"""The real-photo protocol's report: Table 2 in joints beside the paper's numbers, the 45-degree split,
the picture grids of the validation photos, and one HTML page (``reports/real/index.html``).

A grid tile is a validation photo with the model's mesh (shaded, half transparent) and skeleton
drawn where the photo's camera sees them, the predicted root-relative joints placed at the true
wrist (the model predicts no translation), and the true skeleton in thin white lines: what is off
is the model's, not the drawing's. Tiles come fixed and with the photo turned by 90 degrees (the
model sees the turned photo; the truth turns with it). The page embeds every picture as a ``data:``
URI under a Content-Security-Policy that forbids scripts and requests, and all text goes through
Jinja2's autoescaping.
"""

from __future__ import annotations

import base64
import csv
import io
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["PAPER_TABLE2", "table2_rows", "render_markdown", "draw_tile", "picture_grid", "make_grids", "write_report"]

LABELS = {"emlp": "EMLP", "mlp": "MLP", "gnn": "GNN"}
#: The paper's Table 2 (mesh error on Ge et al.'s real set, trained on its 500 photos with meshes,
#: 256 px, 1000 epochs): quoted, not measured here, and a mesh (vertex) error, not a joint error.
PAPER_TABLE2 = {"emlp": (9.67, 10.41), "mlp": (5.33, 143.10), "gnn": (6.02, 138.5)}
FINGER_COLOURS = [(255, 80, 80), (255, 200, 0), (60, 220, 60), (0, 180, 255), (200, 90, 255)]


def _summary(r: Mapping[str, Any], metric: str) -> dict[str, float]:
    rot = [r[f"val_rot{a}"][metric] for a in (90, 180, 270)]
    return {"fixed": r["val"][metric], "rotated": float(np.mean(rot)), "all45": r["val_rot45"][metric],
            "odd45": r["val_rot45"]["odd"][metric]}


def table2_rows(runs: Mapping[str, Mapping[str, Any]], regressor: str = "adapted") -> list[dict[str, Any]]:
    """One row per model: MPJPE fixed / rotated (mean of 90, 180, 270) / all 45-degree multiples / odd
    ones, PA-MPJPE and AUC 20-50 fixed, the 45-degree split, the paper's two mesh errors."""
    rows = []
    for m, run in runs.items():
        r = run["results"][regressor]
        s = _summary(r, "mpjpe")
        split = run["split45"][regressor]
        rows.append({"model": LABELS.get(m, m), **{f"mpjpe_{k}": v for k, v in s.items()},
                     "pa_mpjpe_fixed": r["val"]["pa_mpjpe"], "auc_fixed": r["val"]["auc_20_50"],
                     "pa_mpjpe_rotated": _summary(r, "pa_mpjpe")["rotated"],
                     "interpolation_share": split["interpolation_share"], "model_share": split["model_share"],
                     "saved_regressor_mpjpe_fixed": run["results"]["saved"]["val"]["mpjpe"],
                     "paper_mesh_fixed": PAPER_TABLE2.get(m, (None, None))[0],
                     "paper_mesh_rotated": PAPER_TABLE2.get(m, (None, None))[1],
                     "epoch": run["epoch"], "image_size": run["image_size"]})
    return rows


def _f(v: Any, nd: int = 2) -> str:
    return "-" if v is None else f"{v:.{nd}f}"


def render_markdown(rows: list[dict[str, Any]], meta: Mapping[str, Any]) -> str:
    """Table 2 in joints, the 45-degree split and the times, as Markdown."""
    L = [f"# Real-photo protocol: {meta['target']} ({meta['kind']})", "",
         "Table 2 in joints (MPJPE, mm, root-relative; joints from the mesh by the regressor adapted on the "
         "training split), beside the paper's mesh errors (MPVPE, quoted; another metric, 256 px, 1000 epochs).", "",
         "| model | MPJPE fixed | rotated (90/180/270) | all 45° multiples | odd 45° | PA-MPJPE fixed | AUC 20-50 "
         "| paper fixed (mesh) | paper rotated (mesh) |",
         "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['model']} | {_f(r['mpjpe_fixed'])} | {_f(r['mpjpe_rotated'])} | {_f(r['mpjpe_all45'])} | "
                 f"{_f(r['mpjpe_odd45'])} | {_f(r['pa_mpjpe_fixed'])} | {_f(r['auc_fixed'], 3)} | "
                 f"{_f(r['paper_mesh_fixed'])} | {_f(r['paper_mesh_rotated'])} |")
    L += ["", "The 45-degree cost (odd multiples minus fixed, MPJPE mm), split into the input interpolation's "
          "share (the photo turned by 45 degrees and back, seen upright) and the model's:", "",
          "| model | cost | interpolation share | model share | saved-regressor MPJPE fixed |", "|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['model']} | {_f(r['mpjpe_odd45'] - r['mpjpe_fixed'])} | {_f(r['interpolation_share'])} | "
                 f"{_f(r['model_share'])} | {_f(r['saved_regressor_mpjpe_fixed'])} |")
    times = meta.get("times_s", {})
    L += ["", "Time per part (s, wall; load average at the end "
          f"{', '.join(f'{x:.1f}' for x in meta.get('load_average', []))}, {meta.get('threads')} torch threads): "
          + ", ".join(f"{k} {v:.0f}" for k, v in times.items())]
    return "\n".join(L) + "\n"


def _project(points: np.ndarray, K: np.ndarray) -> np.ndarray:
    return np.stack([K[0, 0] * points[:, 0] / points[:, 2] + K[0, 2], K[1, 1] * points[:, 1] / points[:, 2] + K[1, 2]], 1)


def _scaled_K(K: np.ndarray, scale: float) -> np.ndarray:
    """Intrinsics of the image resized by ``scale`` (pixel centres: ``c -> (c + 0.5) s - 0.5``)."""
    out = np.array(K, dtype=np.float64, copy=True)
    out[0, 0] *= scale
    out[1, 1] *= scale
    out[0, 2] = (out[0, 2] + 0.5) * scale - 0.5
    out[1, 2] = (out[1, 2] + 0.5) * scale - 0.5
    return out


def draw_tile(image: np.ndarray, K: np.ndarray, root: np.ndarray, pred_vertices: np.ndarray, faces: np.ndarray,
              pred_joints: np.ndarray, true_joints: np.ndarray, tile: int = 96, label: str = "") -> Any:
    """One tile (PIL image): ``image (3, S, S)`` float in [0, 1], its camera ``K`` and true wrist ``root``
    (camera frame, mm); meshes and joints root-relative (module docstring)."""
    from PIL import Image, ImageDraw

    from eqhand.hand.skeleton import BONES
    from eqhand.render import rasterize

    photo = Image.fromarray(np.clip(np.rint(np.asarray(image).transpose(1, 2, 0) * 255), 0, 255).astype(np.uint8))
    size = photo.size[0]
    ss = 3
    Kt = _scaled_K(K, tile / size)
    verts = np.asarray(pred_vertices, np.float64) + root
    frags = rasterize(verts, np.asarray(faces, np.int64), _scaled_K(K, tile * ss / size), tile * ss)
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    cos = np.abs((normal * tri.mean(1)).sum(1)) / (np.linalg.norm(normal, axis=1) * np.linalg.norm(tri.mean(1), axis=1)
                                                   + 1e-12)
    grey = 60.0 + 180.0 * cos
    colour = np.zeros((tile * ss, tile * ss, 3))
    m = frags.mask
    colour[m] = np.stack([0.55 * grey, 0.75 * grey, grey], 1)[frags.face[m]]
    cover = m.astype(np.float64)
    colour = colour.reshape(tile, ss, tile, ss, 3).mean((1, 3)) * 1.0
    cover = cover.reshape(tile, ss, tile, ss).mean((1, 3))[..., None]
    base = np.asarray(photo.resize((tile, tile), Image.Resampling.BOX), np.float64)
    a = 0.5 * cover
    mixed = base * (1 - a) + 0.5 * colour
    img = Image.fromarray(np.clip(np.rint(mixed), 0, 255).astype(np.uint8))
    d = ImageDraw.Draw(img)
    true_uv, pred_uv = _project(true_joints + root, Kt), _project(pred_joints + root, Kt)
    for a_, b_ in BONES:
        d.line([tuple(true_uv[a_]), tuple(true_uv[b_])], fill=(255, 255, 255), width=1)
    for a_, b_ in BONES:
        d.line([tuple(pred_uv[a_]), tuple(pred_uv[b_])], fill=FINGER_COLOURS[(b_ - 1) // 4], width=2)
    if label:
        d.rectangle([0, 0, 7 * len(label) + 4, 12], fill=(0, 0, 0))
        d.text((2, 0), label, fill=(255, 255, 255))
    return img


def picture_grid(tiles: list[Any], columns: int = 10) -> Any:
    """Tiles (PIL images of one size) in rows of ``columns``, 2 px apart on black."""
    from PIL import Image

    if not tiles:
        raise ValueError("picture_grid: no tiles")
    t = tiles[0].size[0]
    rows = (len(tiles) + columns - 1) // columns
    cols = min(columns, len(tiles))
    grid = Image.new("RGB", (cols * (t + 2), rows * (t + 2)), (0, 0, 0))
    for k, tile in enumerate(tiles):
        grid.paste(tile, ((k % columns) * (t + 2), (k // columns) * (t + 2)))
    return grid


def _data_uri(img: Any, fmt: str = "JPEG") -> str:
    buf = io.BytesIO()
    img.save(buf, format=fmt, quality=88) if fmt == "JPEG" else img.save(buf, format=fmt)
    return f"data:image/{fmt.lower()};base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def make_grids(runs: Mapping[str, Mapping[str, Any]], data: Path, out: Path) -> list[dict[str, Any]]:
    """The picture grids (PNG files in ``out``) from the predictions saved beside each evaluation."""
    from eqhand.apps.real_eval import validation_set
    from eqhand.data.rotated import Rotated90
    from eqhand.hand.template import template
    from eqhand.hand.joints import JointRegressor

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    val = validation_set(data)
    views = {"fixed": val, "rot90": Rotated90(val, 1)}
    faces = np.asarray(template().faces, np.int64)
    figures = []
    for m, run in runs.items():
        pred = np.load(run["predictions"])
        reg = JointRegressor.from_dict(run["adapted_regressor"])
        for view, ds in views.items():
            verts = pred[view]
            tiles = []
            for i in range(len(ds)):
                s = ds[i]
                true = s["joints3d"].numpy().astype(np.float64)
                pj = reg(verts[i].astype(np.float64))
                err = float(np.linalg.norm(pj - true, axis=1).mean())
                tiles.append(draw_tile(s["image"].numpy(), s["K"].numpy(), s["root"].numpy().astype(np.float64),
                                       verts[i], faces, pj, true, label=f"{i} {err:.0f}mm"))
            grid = picture_grid(tiles)
            path = out / f"grid-{m}-{view}.png"
            with open(path.with_suffix(".tmp"), "wb") as fh:
                grid.save(fh, format="PNG")
            os.replace(path.with_suffix(".tmp"), path)
            figures.append({"model": LABELS.get(m, m), "view": view, "path": path, "uri": _data_uri(grid)})
    return figures


def write_report(runs: Mapping[str, Mapping[str, Any]], meta: Mapping[str, Any], out: Path, *,
                 hands: Mapping[str, Any] | None = None, figures: list[dict[str, Any]] | None = None) -> dict[str, Path]:
    """``table2.md``, ``table2.csv``, ``results.json`` and ``index.html`` in ``out`` (with the grids of
    :func:`make_grids`, drawn before)."""
    from eqcheck.util.atomic import atomic_write_text

    from eqhand.apps.real_page import render_page

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = table2_rows(runs)
    md = render_markdown(rows, meta)
    paths = {"table": out / "table2.md", "csv": out / "table2.csv", "json": out / "results.json",
             "html": out / "index.html"}
    atomic_write_text(paths["table"], md)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]) if rows else ["model"])
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(paths["csv"], buf.getvalue())
    slim = {m: {k: v for k, v in r.items() if k not in ("adapted_regressor",)} for m, r in runs.items()}
    atomic_write_text(paths["json"], json.dumps({"meta": meta, "table2": rows, "handedness": hands, "runs": slim},
                                                indent=1, default=str) + "\n")
    figures = figures or []
    for f in figures:
        paths[f"grid-{f['model']}-{f['view']}"] = f["path"]
    atomic_write_text(paths["html"], render_page(rows, meta, figures, hands))
    return paths
