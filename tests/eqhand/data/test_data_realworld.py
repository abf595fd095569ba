import shutil

import numpy as np
import pytest
import torch

from eqhand.data.errors import DataFileError
from eqhand.data.realworld import RealWorldDataset, read_obj, remove_arm
from eqhand.render import rotate_pixels, rotate_points

from ge2019_fixture import BACKGROUND, CAM, _crop_K, shade, write_obj


def _hand_pixels(img):
    return np.abs(img.astype(int) - BACKGROUND.astype(int)).sum(axis=-1) > 30


def test_loads_the_layout_in_mm_root_relative(ge2019_dir):
    root, truth = ge2019_dir
    ds = RealWorldDataset(root)
    assert len(ds) == 3
    for k in range(3):
        rec = ds.record(k)
        t = truth[k]
        assert rec["vertices_cam"].shape == (954, 3)
        assert np.allclose(rec["vertices_cam"], t["vertices_cam"], atol=1e-3)  # cm -> mm, arm removed
        assert np.allclose(rec["root"], t["joints_cam"][0], atol=1e-3)  # wrist
        assert np.allclose(rec["vertices"], t["vertices_cam"] - t["joints_cam"][0], atol=1e-3)
        assert np.allclose(rec["K"], _crop_K(CAM, t["bbox"]), atol=1e-4)
        # the mesh silhouette (mask) lies on the hand in the crop image
        hand = _hand_pixels(rec["image"])
        iou = (hand & rec["mask"]).sum() / (hand | rec["mask"]).sum()
        assert iou > 0.9
    assert ds.faces.shape == (1904, 3) and len(ds.topology_hash()) == 64
    s = ds[0]
    assert s["image"].shape == (3, 256, 256) and s["vertices"].shape == (954, 3)
    assert RealWorldDataset(root, indices=[1])[0]["index"] == 1
    small = RealWorldDataset(root, size=64)[0]
    assert small["image"].shape == (3, 64, 64) and small["mask"].shape == (64, 64)


def test_recentred_crops_obey_the_convention(ge2019_dir):
    root, truth = ge2019_dir
    plain, cen = RealWorldDataset(root), RealWorldDataset(root, recentre=True)
    for k in range(3):
        a, b = plain.record(k), cen.record(k)
        K = b["K"].astype(np.float64)
        assert K[0, 0] == K[1, 1] and K[0, 2] == K[1, 2] == 127.5
        off = np.abs(a["K"][:2, 2] - 127.5).max()
        assert off > 20  # the fixture's crops are off-centre, like the real ones
        # the 3D data turned rigidly with the virtual camera
        assert np.allclose(np.linalg.norm(b["vertices"], axis=1), np.linalg.norm(a["vertices"], axis=1), atol=1e-3)
        # the warped image matches a direct render in the virtual camera
        direct = shade(b["vertices_cam"].astype(np.float64), truth[k]["faces"], K, 256)
        inside = b["image"].sum(axis=-1) > 0  # pixels that came from inside the crop (fill is 0)
        assert inside.mean() > 0.5
        h1, h2 = _hand_pixels(b["image"]) & inside, _hand_pixels(direct) & inside
        assert (h1 & h2).sum() / (h1 | h2).sum() > 0.9
        assert (h2 & b["mask"]).sum() / (h2 | b["mask"]).sum() > 0.97
        # rotated validation is exact here: projecting Rz(-90) points gives the rot90'd 2D joints
        j = b["joints3d"].astype(np.float64) + b["root"]
        from eqhand.render import project_with_K

        turned = project_with_K(rotate_points(j, 90), K)
        assert np.allclose(turned, rotate_pixels(b["joints2d"], 90, 256), atol=1e-3)
        # negative control: with the off-centre crop camera it is off by many pixels
        ja = a["joints3d"].astype(np.float64) + a["root"]
        bad = project_with_K(rotate_points(ja, 90), a["K"].astype(np.float64))
        assert np.abs(bad - rotate_pixels(a["joints2d"], 90, 256)).max() > 20


def _copy(ge2019_dir, tmp_path):
    root, _ = ge2019_dir
    dst = tmp_path / "rw"
    shutil.copytree(root, dst)
    return dst


def test_errors_name_the_file(ge2019_dir, tmp_path):
    with pytest.raises(DataFileError, match="does not exist"):
        RealWorldDataset(tmp_path / "nowhere")
    d = _copy(ge2019_dir, tmp_path)
    (d / "pose_gt.mat").unlink()
    with pytest.raises(DataFileError, match="pose_gt.mat is missing"):
        RealWorldDataset(d)
    (d / "pose_gt.mat").write_bytes(b"not a mat file at all")
    with pytest.raises(DataFileError, match="pose_gt.mat is not a readable MATLAB"):
        RealWorldDataset(d)


def test_mesh_errors(ge2019_dir, tmp_path):
    d = _copy(ge2019_dir, tmp_path)
    ds = RealWorldDataset(d)
    v, f = read_obj(d / "real_hand_3D_mesh" / "00001.obj")
    write_obj(d / "real_hand_3D_mesh" / "00001.obj", v[:1000], f[f.max(axis=1) < 1000])
    with pytest.raises(DataFileError, match=r"00001.obj has 1000 vertices, expected 1010"):
        ds.record(1)
    v[5, 1] = np.nan
    write_obj(d / "real_hand_3D_mesh" / "00002.obj", v, f)
    with pytest.raises(DataFileError, match="00002.obj contains NaN"):
        ds.record(2)
    (d / "real_hand_3D_mesh" / "00000.obj").unlink()
    with pytest.raises(DataFileError, match="00000.obj is missing"):
        ds.record(0)
    (d / "images" / "00001.jpg").write_bytes(b"garbage")
    with pytest.raises(DataFileError, match="00001.jpg is not a readable image"):
        ds.record(1)
    # the arm removal keeps exactly 954 vertices and drops the arm faces
    vv, ff = remove_arm(np.zeros((1010, 3)), np.array([[0, 1, 2], [472, 473, 474], [600, 601, 602]]))
    assert vv.shape == (954, 3) and ff.tolist() == [[0, 1, 2], [544, 545, 546]]


# ------------------------------------------------------------------ joints only (the public layout)

from eqhand.data.realworld import split_indices  # noqa: E402
from eqhand.hand.handedness import chirality  # noqa: E402


@pytest.fixture(scope="module")
def joints_only_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("ge2019_joints_only")
    return root, write_joints_only(root)


def write_joints_only(root, n=7):
    from ge2019_fixture import write_ge2019_fixture

    return write_ge2019_fixture(root, n=n, meshes=False, left=True)


def test_joints_only_layout_loads_as_shipped(joints_only_dir):
    root, truth = joints_only_dir
    assert not (root / "real_hand_3D_mesh").exists()
    ds = RealWorldDataset(root)
    assert not ds.has_meshes and len(ds) == 7
    for k in (0, 3):
        rec = ds.record(k)
        assert not rec["has_mesh"] and rec["is_left"]
        assert np.isnan(rec["vertices"]).all() and not rec["mask"].any()
        assert np.allclose(rec["root"], truth[k]["joints_cam"][0], atol=1e-3)
        assert np.allclose(rec["joints3d"] + rec["root"], truth[k]["joints_cam"], atol=1e-3)  # cm -> mm
        assert chirality(rec["joints3d"]) == -1  # left hands, like the real photos
    s = RealWorldDataset(root, recentre=True, size=64)[2]
    assert s["image"].shape == (3, 64, 64) and s["has_mesh"] is False and s["is_left"] is True
    assert torch.isnan(s["vertices"]).all() and torch.isfinite(s["joints3d"]).all()
    with pytest.raises(DataFileError, match="joints only"):
        ds.faces
    with pytest.raises(DataFileError, match="real_hand_3D_mesh is missing"):
        RealWorldDataset(root, meshes=True)


def test_meshes_are_used_when_present_and_can_be_ignored(ge2019_dir):
    root, _ = ge2019_dir
    assert RealWorldDataset(root).has_meshes and RealWorldDataset(root).record(0)["has_mesh"]
    ds = RealWorldDataset(root, meshes=False)
    rec = ds.record(0)
    assert not rec["has_mesh"] and np.isnan(rec["vertices"]).all()
    assert np.allclose(rec["joints3d"], RealWorldDataset(root).record(0)["joints3d"])
    assert not rec["is_left"]  # the mesh fixture has right hands


def test_paper_split_and_its_proportional_version():
    assert (len(split_indices("train", 583)), len(split_indices("val", 583))) == (500, 83)
    assert split_indices("val", 583)[0] == 500
    assert list(split_indices("train", 7)) == [0, 1, 2, 3, 4, 5] and list(split_indices("val", 7)) == [6]
    with pytest.raises(ValueError, match="unknown split"):
        split_indices("test", 7)


def test_data_check_accepts_the_joints_only_layout(joints_only_dir, capsys):
    from eqhand.data import commands

    root, _ = joints_only_dir
    assert commands.main(["check", "--real-world", str(root)]) == 0
    out = capsys.readouterr().out
    assert "7 samples, joints only" in out and "7 left hands" in out
