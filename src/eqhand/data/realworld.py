"""Loader for the real-world dataset of Ge et al. 2019 ("3D Hand Shape and Pose Estimation from a
Single RGB Image"), in its original on-disk layout, yielding the sample dict of docs/CONVENTIONS.md.

Layout (``root``, e.g. ``data/real_world_testset``)::

    images/00000.jpg ... 00582.jpg   256 x 256 JPEG crops
    params.mat     image_path (583 strings 'images/00000.jpg'), cam_param (583 x 4: fx, fy, u0, v0
                   of the original frame), bbox (583 x 4 int32: x, y, w, h, square),
                   pose_root (583 x 3), pose_scale (1 x 583)
    pose_gt.mat    pose_gt (583 x 21 x 3 float32): joints in camera coordinates, cm; order wrist,
                   thumb MCP..tip, index, middle, ring, little (eqhand.hand.skeleton's order)
    real_hand_3D_mesh/00000.obj ...  (shipped separately; ``mesh_dir`` may point elsewhere):
                   camera coordinates, cm, on a 1010-vertex template; the arm, vertices
                   [473, 529), is removed here, leaving the 954 vertices (and 1892 faces) of the
                   paper. OBJs that already have 954 vertices are taken as they are.

Conversions: cm -> mm (x 10); ``root`` is the wrist joint; the crop's intrinsics are
``[fx, fy, u0 - x, v0 - y] * S / w`` (``S`` the crop size, ``w`` the box width), as in the
release's code. The data has no masks: ``mask`` is the silhouette of the ground-truth mesh,
rasterised with the crop's camera (:mod:`eqhand.render.rasterizer`).

**Re-centred crops** (``recentre=True``). The crops' principal points lie far from the image
centre, so turning the camera about its optical axis is a rotation of the image about the
principal point, not about the centre, and ``rot90`` of a crop is not a rotation of the scene. The
loader then re-renders each crop through a *virtual camera*: rotate the camera by ``R`` so that
its optical axis passes through the crop's centre pixel, with ``K' = [[f, 0, c], [0, f, c], [0, 0, 1]]``
(``f = sqrt(fx fy)`` of the crop, ``c = (S - 1) / 2``); the image is warped by the homography
``K_crop R^T K'^-1`` (bilinear, ``fill`` outside the crop) and all 3D quantities are rotated by
``R``. In that frame the data obey the convention of the synthetic data exactly: rotating the image
by ``rot90`` and the points by ``Rz(-90 k)`` gives another valid sample.

**Joints only** (the set as the public repository ships it: images, ``params.mat``,
``pose_gt.mat``, no meshes). ``meshes=None`` (default) uses the meshes when the mesh folder exists
and loads joints only otherwise; ``meshes=False`` never reads them, ``meshes=True`` requires them.
Without meshes a sample has ``has_mesh = False``, ``vertices``/``vertices_cam`` filled with NaN
(so that a mesh metric computed by mistake is NaN, never a number) and an all-False ``mask``;
joints, intrinsics and the image are as with meshes. Every sample carries ``is_left``, from the
chirality of its joints (:func:`eqhand.hand.handedness.chirality`; the photos of Ge et al.'s set
are all left hands).

**Splits.** ``indices="train"`` / ``"val"``: the paper's 500 / 83 (here the first 500 and the
last 83; the paper does not say which) for the 583-sample set; for a set of another size the
same proportion (:func:`split_indices`), so that small fixtures split the same way.

Clear errors (:class:`~eqhand.data.errors.DataFileError`, naming the file) for a wrong path, a
missing or corrupt file, a mesh with the wrong vertex count or NaNs.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from torch.utils.data import Dataset

from ..hand.handedness import chirality
from ..render import project_with_K, rasterize
from .errors import DataFileError
from .samples import record_to_sample
from .errors import DataError
from ..errors import UsageError

__all__ = ["ARM_RANGE", "N_PAPER", "N_TEMPLATE_WITH_ARM", "N_VERTICES", "RealWorldDataset", "TRAIN_INDICES",
           "VAL_INDICES", "looks_like_ge2019", "read_obj", "read_square_crop", "remove_arm", "split_indices", "virtual_camera",
           "warp_to_virtual"]

ARM_RANGE = (473, 529)
N_TEMPLATE_WITH_ARM = 1010
N_VERTICES = 954
TRAIN_INDICES = range(0, 500)
VAL_INDICES = range(500, 583)
"""The paper's split: 500 training and 83 validation pairs (here: the first 500 and the last 83)."""
N_PAPER = 583


def split_indices(name: str, n: int) -> range:
    """``train`` / ``val`` indices of an ``n``-sample set: the paper's 500 / 83 for 583, else the same share."""
    if name not in ("train", "val"):
        raise UsageError(f"unknown split {name!r}: expected 'train' or 'val' (or pass a sequence of indices)")
    n_train = 500 if n == N_PAPER else min(max(1, round(n * 500 / N_PAPER)), n - 1)
    return range(0, n_train) if name == "train" else range(n_train, n)


def _loadmat(path: Path) -> dict:
    import scipy.io

    if not path.is_file():
        raise DataFileError(path, "is missing: expected it in Ge et al.'s real-world layout "
                                  "(images/, params.mat, pose_gt.mat, real_hand_3D_mesh/)")
    try:
        return scipy.io.loadmat(str(path))
    except Exception as exc:
        raise DataFileError(path, f"is not a readable MATLAB .mat file ({type(exc).__name__}: {exc})") from None


def _need(mat: dict, key: str, path: Path) -> np.ndarray:
    if key not in mat:
        found = sorted(k for k in mat if not k.startswith("__"))
        raise DataFileError(path, f"has no variable {key!r} (found: {', '.join(found) or 'none'})")
    return mat[key]


def _numbers(mat: dict, key: str, path: Path) -> np.ndarray:
    """Variable ``key`` of ``mat`` as a float64 array; a clear error when it holds anything else
    (strings, cells, structs) instead of numbers."""
    value = _need(mat, key, path)
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        kind = getattr(np.asarray(value, dtype=object), "dtype", None)
        raise DataFileError(path, f"variable {key!r} holds {kind} data, expected numbers (a numeric MATLAB "
                                  "matrix, as Ge et al.'s release ships)") from None


def read_square_crop(path: Path) -> np.ndarray:
    """The RGB crop at ``path`` as ``(S, S, 3)`` uint8; a :class:`DataFileError` naming the file when
    it is not a readable image or not square (both real-world layouts ship square crops)."""
    from PIL import Image  # Pillow: only when an image is read

    try:
        with Image.open(path) as im:
            image = np.asarray(im.convert("RGB"))
    except Exception as exc:
        raise DataFileError(path, f"is not a readable image ({exc})") from None
    if image.shape[0] != image.shape[1]:
        raise DataFileError(path, f"is {image.shape[1]}x{image.shape[0]}, expected a square crop")
    return image


def _strings(arr: np.ndarray) -> list[str]:
    """MATLAB cell arrays of strings or char matrices -> list of str."""
    a = np.asarray(arr)
    if a.dtype.kind == "U":
        return [str(s).strip() for s in a.reshape(-1)]
    out = []
    for e in a.reshape(-1):
        e = np.asarray(e).reshape(-1)
        out.append(str(e[0]).strip() if e.size else "")
    return out


def read_obj(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(V, 3)`` float64 and triangle faces ``(F, 3)`` int64 (0-based) of an OBJ file."""
    path = Path(path)
    if not path.is_file():
        raise DataFileError(path, "is missing: the meshes ship separately from the images; pass "
                                  "mesh_dir= the folder that holds 00000.obj ...")
    verts, faces = [], []
    try:
        with open(path, "r", encoding="utf-8", errors="strict") as fh:
            for line in fh:
                if line.startswith("v "):
                    parts = line.split()
                    verts.append([float(parts[1]), float(parts[2]), float(parts[3])])
                elif line.startswith("f "):
                    idx = [int(p.split("/")[0]) for p in line.split()[1:]]
                    for k in range(1, len(idx) - 1):  # fan-triangulate polygons
                        faces.append([idx[0], idx[k], idx[k + 1]])
    except (ValueError, IndexError, UnicodeDecodeError) as exc:
        raise DataFileError(path, f"is not a valid OBJ file ({exc})") from None
    v = np.array(verts, dtype=np.float64).reshape(-1, 3)
    f = np.array(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) and (f.min() < 1 or f.max() > len(v)):
        raise DataFileError(path, f"has face indices outside 1..{len(v)}")
    return v, f - 1


def remove_arm(vertices: np.ndarray, faces: np.ndarray, path: str | os.PathLike = "<mesh>") -> tuple[np.ndarray, np.ndarray]:
    """Drop the arm vertices [473, 529) of the 1010-vertex template (and the faces that use them)."""
    n = len(vertices)
    if n == N_VERTICES:
        return vertices, faces
    if n != N_TEMPLATE_WITH_ARM:
        raise DataFileError(path, f"has {n} vertices, expected {N_TEMPLATE_WITH_ARM} (the template with the "
                                  f"arm) or {N_VERTICES} (without it)")
    a, b = ARM_RANGE
    keep = np.ones(n, dtype=bool)
    keep[a:b] = False
    remap = np.full(n, -1, dtype=np.int64)
    remap[keep] = np.arange(int(keep.sum()))
    fk = faces[np.all(keep[faces], axis=1)]
    return vertices[keep], remap[fk]


def virtual_camera(K_crop: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """``(R, K')``: the rotation that points the optical axis at the crop centre, and the centred K'."""
    c = (size - 1) / 2.0
    ray = np.linalg.solve(K_crop, np.array([c, c, 1.0]))
    ray /= np.linalg.norm(ray)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(ray, z)
    s = np.linalg.norm(axis)
    cth = float(ray @ z)
    if s < 1e-12:
        R = np.eye(3)
    else:
        k = axis / s
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R = np.eye(3) + s * kx + (1 - cth) * kx @ kx
    f = float(np.sqrt(K_crop[0, 0] * K_crop[1, 1]))
    Kv = np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])
    return R, Kv


def warp_to_virtual(image: np.ndarray, K_crop: np.ndarray, R: np.ndarray, Kv: np.ndarray,
                    fill: float = 0.0) -> np.ndarray:
    """Resample ``image (S, S, 3)`` as seen by the virtual camera ``(R, Kv)``; float64 in [0, 255]."""
    from scipy.ndimage import map_coordinates

    s = image.shape[0]
    H = K_crop @ R.T @ np.linalg.inv(Kv)
    v, u = np.meshgrid(np.arange(s, dtype=np.float64), np.arange(s, dtype=np.float64), indexing="ij")
    p = np.stack([u.ravel(), v.ravel(), np.ones(s * s)])
    q = H @ p
    su, sv = q[0] / q[2], q[1] / q[2]
    out = np.stack([map_coordinates(image[..., ch].astype(np.float64), [sv, su], order=1, mode="constant", cval=fill)
                    for ch in range(image.shape[2])], axis=-1)
    return out.reshape(s, s, image.shape[2])


@dataclass(frozen=True)
class _Params:
    image_paths: list
    cam: np.ndarray
    bbox: np.ndarray
    joints_cm: np.ndarray


class RealWorldDataset(Dataset):
    """Ge et al. 2019's real-world set as a torch Dataset (see the module docstring).

    ``indices``: a subset (``"train"``, ``"val"``, or a sequence of ints; default all);
    ``size``: block-average the 256 px crops down (a divisor of the crop size);
    ``recentre``: re-render through the virtual camera whose principal point is the image centre;
    ``mesh_dir``: where the OBJ meshes are (default ``root/real_hand_3D_mesh``);
    ``meshes``: ``None`` use them when ``mesh_dir`` exists, ``False`` joints only, ``True`` required.
    """

    def __init__(self, root: str | os.PathLike, indices=None, size: int | None = None, recentre: bool = False,
                 mesh_dir: str | os.PathLike | None = None, fill: float = 0.0, meshes: bool | None = None):
        self.root = Path(root)
        if not self.root.is_dir():
            raise DataFileError(self.root, "does not exist or is not a folder: expected Ge et al.'s real-world "
                                           "test set (e.g. data/real_world_testset with images/, params.mat, "
                                           "pose_gt.mat)")
        self.mesh_dir = Path(mesh_dir) if mesh_dir is not None else self.root / "real_hand_3D_mesh"
        if meshes is True and not self.mesh_dir.is_dir():
            raise DataFileError(self.mesh_dir, "is missing: the meshes ship separately from the images; pass "
                                               "mesh_dir= the folder that holds 00000.obj ..., or meshes=None to "
                                               "load the joints only")
        self.has_meshes = bool(meshes) if meshes is not None else self.mesh_dir.is_dir()
        self.params = self._read_params()
        n = len(self.params.image_paths)
        if indices is None:
            indices = range(n)
        elif isinstance(indices, str):
            if indices not in ("train", "val"):
                raise UsageError("indices must be 'train', 'val', None or a sequence of ints")
            indices = split_indices(indices, n)
        self.indices = [int(i) for i in indices]
        bad = [i for i in self.indices if not 0 <= i < n]
        if bad:
            raise DataError(f"indices {bad[:5]} out of range: {self.root / 'params.mat'} lists {n} samples")
        self.size = size
        self.recentre = bool(recentre)
        self.fill = float(fill)
        self._faces: np.ndarray | None = None

    def _read_params(self) -> _Params:
        pp = self.root / "params.mat"
        params = _loadmat(pp)
        paths = _strings(_need(params, "image_path", pp))
        cam = _numbers(params, "cam_param", pp)
        bbox = _numbers(params, "bbox", pp)
        n = len(paths)
        if cam.shape != (n, 4):
            raise DataFileError(pp, f"cam_param has shape {cam.shape}, expected ({n}, 4) = [fx, fy, u0, v0] per image")
        if bbox.shape != (n, 4):
            raise DataFileError(pp, f"bbox has shape {bbox.shape}, expected ({n}, 4) = [x, y, w, h] per image")
        for name, arr in (("cam_param", cam), ("bbox", bbox)):
            if not np.all(np.isfinite(arr)):
                rows = np.nonzero(~np.all(np.isfinite(arr), axis=1))[0]
                raise DataFileError(pp, f"{name} has NaN/inf in rows {rows[:5].tolist()}")
        if np.any(bbox[:, 2] <= 0):
            raise DataFileError(pp, "bbox has a non-positive width")
        gp = self.root / "pose_gt.mat"
        joints = _numbers(_loadmat(gp), "pose_gt", gp)
        if joints.shape != (n, 21, 3):
            raise DataFileError(gp, f"pose_gt has shape {joints.shape}, expected ({n}, 21, 3) (cm, camera frame)")
        if not np.all(np.isfinite(joints)):
            rows = np.nonzero(~np.all(np.isfinite(joints), axis=(1, 2)))[0]
            raise DataFileError(gp, f"pose_gt has NaN/inf for samples {rows[:5].tolist()}")
        return _Params(paths, cam, bbox, joints)

    def __len__(self) -> int:
        return len(self.indices)

    @property
    def faces(self) -> np.ndarray:
        """Faces ``(F, 3)`` of the 954-vertex mesh (read from the first sample's OBJ).

        This is Ge et al.'s topology, not the synthetic template's: use it (and
        :meth:`topology_hash`) for the Laplacian loss and the GNN when training on this data.
        """
        if not self.has_meshes:
            raise DataFileError(self.mesh_dir, "is missing: this set is loaded with joints only, so it has no "
                                               "mesh faces; pass mesh_dir= the folder of the separately shipped "
                                               "real_hand_3D_mesh OBJs to train or evaluate on meshes")
        if self._faces is None:
            self.record(0)
        return self._faces

    def topology_hash(self) -> str:
        """SHA-256 of this data's faces (differs from the synthetic template's: other topology)."""
        from ..hand.template import topology_hash

        return topology_hash(self.faces, N_VERTICES)

    def crop_intrinsics(self, i: int, size: int) -> np.ndarray:
        fx, fy, u0, v0 = self.params.cam[i]
        x, y, w, _ = self.params.bbox[i]
        s = size / w
        return np.array([[fx * s, 0.0, (u0 - x) * s], [0.0, fy * s, (v0 - y) * s], [0.0, 0.0, 1.0]])

    def record(self, k: int) -> dict:
        """The numpy record of the ``k``-th selected sample (image ``(S, S, 3)`` uint8, full size)."""
        if not -len(self) <= k < len(self):
            raise IndexError(f"sample {k} out of range for {len(self)} samples")
        i = self.indices[k]
        img_path = self.root / self.params.image_paths[i]
        if not img_path.is_file():
            raise DataFileError(img_path, f"is missing (listed as image_path[{i}] in {self.root / 'params.mat'})")
        image = read_square_crop(img_path)
        size = image.shape[0]
        joints = self.params.joints_cm[i] * 10.0
        K = self.crop_intrinsics(i, size)
        verts, f = None, None
        if self.has_meshes:
            mesh_path = self.mesh_dir / f"{i:05d}.obj"
            v, f = read_obj(mesh_path)
            v, f = remove_arm(v, f, mesh_path)
            if not np.all(np.isfinite(v)):
                raise DataFileError(mesh_path, "contains NaN/inf vertex coordinates")
            if self._faces is None:
                self._faces = f
            verts = v * 10.0
        if self.recentre:
            R, Kv = virtual_camera(K, size)
            image = np.clip(np.round(warp_to_virtual(image, K, R, Kv, fill=self.fill)), 0, 255).astype(np.uint8)
            joints, K = joints @ R.T, Kv
            verts = verts @ R.T if verts is not None else None
        root = joints[0]
        if verts is not None:
            mask = rasterize(verts, f, K, size).mask
        else:
            verts = np.full((N_VERTICES, 3), np.nan)
            mask = np.zeros((size, size), dtype=bool)
        return {
            "image": image,
            "mask": mask,
            "vertices": (verts - root).astype(np.float32),
            "vertices_cam": verts.astype(np.float32),
            "joints3d": (joints - root).astype(np.float32),
            "joints2d": project_with_K(joints, K).astype(np.float32),
            "K": K.astype(np.float32),
            "root": root.astype(np.float32),
            "rotation_deg": 0.0,
            "extra_rotation_deg": 0.0,
            "index": i,
            "has_mesh": self.has_meshes,
            "is_left": bool(chirality(joints) < 0),
        }

    def __getitem__(self, k: int) -> dict:
        rec = self.record(k)
        sample = record_to_sample(rec, self.size)
        sample["has_mesh"], sample["is_left"] = rec["has_mesh"], rec["is_left"]
        return sample


def looks_like_ge2019(path: str | os.PathLike) -> bool:
    """True when ``path`` has the files of the real-world layout."""
    p = Path(path)
    return (p / "params.mat").is_file() and (p / "pose_gt.mat").is_file()

