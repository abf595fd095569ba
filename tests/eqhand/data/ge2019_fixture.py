"""A small fixture in the on-disk layout of Ge et al. 2019's real-world set, written by the tests.

Three samples (``n``): synthetic hands (eqhand.hand) placed in an original 640x480 camera with fx != fy and
an off-centre principal point, rendered straight into their 256x256 crop (the crop's intrinsics are
[fx, fy, u0 - x, v0 - y] * 256 / w), with meshes saved as 1010-vertex OBJs in cm (56 fake arm
vertices inserted at [473, 529)) and joints in cm. No real data is used or committed.

``meshes=False`` writes the set as the public repository ships it (no ``real_hand_3D_mesh``);
``left=True`` makes left hands, like every photo of the real set.
"""

from __future__ import annotations

import numpy as np

from eqhand.data.synthetic import SynthConfig, _state
from eqhand.render import rasterize
from eqhand.render.shading import normalise, vertex_normals

CAM = np.array([610.0, 590.0, 331.0, 247.0])  # fx, fy, u0, v0 of the original frame
CROP = 256
BACKGROUND = np.array([40, 60, 90], dtype=np.uint8)


def _crop_K(cam, bbox, size=CROP):
    fx, fy, u0, v0 = cam
    x, y, w, _ = bbox
    s = size / w
    return np.array([[fx * s, 0, (u0 - x) * s], [0, fy * s, (v0 - y) * s], [0, 0, 1.0]])


def shade(vertices, faces, K, size):
    """Flat grey-skin shading on a flat background, uint8 (S, S, 3)."""
    fr = rasterize(vertices, faces, K, size)
    img = np.empty((size, size, 3), np.uint8)
    img[...] = BACKGROUND
    n = vertex_normals(vertices, faces)
    m = fr.mask
    tri = faces[fr.face[m]]
    b = fr.bary[m]
    nn = normalise(b[:, :1] * n[tri[:, 0]] + b[:, 1:2] * n[tri[:, 1]] + b[:, 2:] * n[tri[:, 2]])
    lum = 0.35 + 0.65 * np.clip(-nn[:, 2], 0, 1)
    img[m] = np.clip(lum[:, None] * [230, 180, 150], 0, 255).astype(np.uint8)
    return img


def write_obj(path, vertices_cm, faces):
    with open(path, "w") as fh:
        for v in vertices_cm:
            fh.write(f"v {v[0]:.7f} {v[1]:.7f} {v[2]:.7f}\n")
        for f in faces:
            fh.write(f"f {f[0] + 1} {f[1] + 1} {f[2] + 1}\n")


def with_arm(vertices, faces):
    """Insert 56 arm vertices at [473, 529) and faces among them (the loader must drop both)."""
    a, n_arm = 473, 56
    arm = vertices[:n_arm] * [1.0, 1.0, 1.0] + [0.0, 8.0, 0.0]
    v = np.concatenate([vertices[:a], arm, vertices[a:]])
    f = np.where(faces >= a, faces + n_arm, faces)
    arm_faces = np.array([[a + i, a + i + 1, a + i + 2] for i in range(n_arm - 2)])
    return v, np.concatenate([f, arm_faces, [[0, a, a + 1]]])


def write_ge2019_fixture(root, n=3, meshes=True, left=False):
    """Write the fixture under ``root``; returns the ground truth of each sample."""
    import scipy.io
    from PIL import Image

    (root / "images").mkdir()
    if meshes:
        (root / "real_hand_3D_mesh").mkdir()
    cfg = SynthConfig(size=64, left_fraction=1.0 if left else 0.0)
    paths, cams, boxes, joints_all, truth = [], [], [], [], []
    for i in range(n):
        up, _ = _state(5, "train", i, cfg)
        shift = [40.0 * ((i % 3) - 1), -30.0, 180.0]  # off the optical axis
        verts = up.scene.vertices + shift
        joints = up.joints_cam + shift
        fx, fy, u0, v0 = CAM
        uv = np.stack([fx * verts[:, 0] / verts[:, 2] + u0, fy * verts[:, 1] / verts[:, 2] + v0], 1)
        lo, hi = uv.min(0), uv.max(0)
        w = int(np.ceil((hi - lo).max() * 1.25))
        x, y = int((lo[0] + hi[0]) / 2 - w / 2), int((lo[1] + hi[1]) / 2 - w / 2)
        bbox = np.array([x, y, w, w], np.int32)
        faces = up.scene.faces
        img = shade(verts, faces, _crop_K(CAM, bbox), CROP)
        Image.fromarray(img).save(root / "images" / f"{i:05d}.jpg", quality=95)
        if meshes:
            v1010, f1010 = with_arm(verts / 10.0, faces)
            write_obj(root / "real_hand_3D_mesh" / f"{i:05d}.obj", v1010, f1010)
        paths.append(f"images/{i:05d}.jpg")
        cams.append(CAM)
        boxes.append(bbox)
        joints_all.append(joints / 10.0)
        truth.append({"vertices_cam": verts, "joints_cam": joints, "bbox": bbox, "faces": faces})
    n = len(paths)
    scipy.io.savemat(root / "params.mat", {
        "image_path": np.array(paths, dtype=object).reshape(1, n),
        "cam_param": np.array(cams), "bbox": np.array(boxes, np.int32),
        "pose_root": np.array(joints_all)[:, 0], "pose_scale": np.ones((1, n))})
    scipy.io.savemat(root / "pose_gt.mat", {"pose_gt": np.array(joints_all, np.float32)})
    return truth
