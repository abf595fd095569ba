"""eqhand predict: meshes in three formats and an overlay; conversions with notices; non-images refused."""

import numpy as np
import pytest
import torch
import trimesh
from PIL import Image

from eqhand.apps.predict import NotAnImage, export_mesh, load_image, overlay, predict_files
from eqhand.errors import UsageError
from eqhand.hand.template import template
from training_standins import BarData, blueprint, faces, one_step_checkpoint


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return one_step_checkpoint(tmp_path_factory.mktemp("run"), "standin_sym")


def varied(w, h=None, seed=0):
    """A noise image (predict refuses an image whose pixels all have one value)."""
    return Image.fromarray(np.random.default_rng(seed).integers(0, 256, (h or w, w, 3), dtype=np.uint8))


def predict(ckpt, images, out, **kw):
    logs = []
    recs = predict_files(ckpt, images, out, blueprint=blueprint(),
                         log=logs.append, **kw)
    return recs, logs


def test_writes_meshes_and_overlay(checkpoint, tmp_path):
    img = tmp_path / "hand.png"
    Image.fromarray((np.asarray(BarData(1)[0]["image"].permute(1, 2, 0)) * 255).astype(np.uint8)).save(img)
    recs, logs = predict(checkpoint, [img], tmp_path / "out")
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == [".eqhand-predict.json", "hand.glb", "hand.obj", "hand.ply", "hand_overlay.png"]
    assert recs[0]["notices"] == [] and recs[0]["vertices_shape"] == [954, 3]
    for ext in ("ply", "obj", "glb"):
        mesh = trimesh.load(tmp_path / "out" / f"hand.{ext}", force="mesh", process=False)
        assert mesh.vertices.shape == (954, 3) and len(mesh.faces) == len(faces())
    with Image.open(tmp_path / "out" / "hand_overlay.png") as ov:
        assert ov.size == (256, 256) and ov.mode == "RGB"
    assert any("wrote" in line for line in logs)


@pytest.mark.parametrize("mode, size, expect", [
    ("RGBA", (16, 16), "alpha: composited over black"),
    ("L", (16, 16), "L image converted to RGB"),
    ("I;16", (16, 16), "high bit depth"),
    ("P", (16, 16), "P image converted to RGB"),
    ("RGB", (30, 20), "30x20 is not square: centre-cropped to 20x20"),
    ("RGB", (64, 64), "resized 64x64 to 16x16"),
])
def test_conversions_with_notices(tmp_path, mode, size, expect):
    rng = np.random.default_rng(0)
    if mode == "I;16":
        img = Image.fromarray(rng.integers(0, 65535, size[::-1], dtype=np.uint16))
    else:
        img = Image.fromarray(rng.integers(0, 255, (*size[::-1], 3), dtype=np.uint8)).convert(mode)
    path = tmp_path / ("x.png" if mode != "RGB" or size[0] == size[1] else "x.jpg")
    img.save(path)
    tensor, square, notices = load_image(path, 16)
    assert tensor.shape == (3, 16, 16) and tensor.dtype == torch.float32
    assert 0.0 <= float(tensor.min()) and float(tensor.max()) <= 1.0
    assert any(expect in n for n in notices), notices


def test_exif_orientation_is_applied(tmp_path):
    arr = np.zeros((8, 16, 3), dtype=np.uint8)
    arr[:, :8] = 255
    img = Image.fromarray(arr)
    exif = img.getexif()
    exif[0x0112] = 6  # rotate 90 degrees clockwise on display
    p = tmp_path / "o.jpg"
    img.save(p, exif=exif.tobytes())
    tensor, square, notices = load_image(p, 8)
    assert square.size == (8, 8) and any("EXIF orientation" in n for n in notices)


def test_non_images_are_refused_before_anything_is_written(checkpoint, tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    good = tmp_path / "ok.png"
    Image.new("RGB", (16, 16)).save(good)
    out = tmp_path / "out"
    with pytest.raises(NotAnImage, match=r"notes.txt is not an image file Pillow can read"):
        predict(checkpoint, [good, text], out)
    assert not out.exists() or list(out.iterdir()) == []
    with pytest.raises(FileNotFoundError, match="image not found"):
        load_image(tmp_path / "missing.png", 16)
    with pytest.raises(NotAnImage, match="is a directory"):
        load_image(tmp_path, 16)
    with pytest.raises(UsageError, match="unknown mesh formats"):
        predict(checkpoint, [good], out, formats=["stl"])


def test_duplicate_names_do_not_overwrite(checkpoint, tmp_path):
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        varied(16).save(tmp_path / d / "hand.png")
    predict(checkpoint, [tmp_path / "a" / "hand.png", tmp_path / "b" / "hand.png"], tmp_path / "out", formats=["ply"],
            with_overlay=False)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [".eqhand-predict.json", "hand.ply", "hand_2.ply"]


def test_overlay_rotates_with_the_mesh():
    # a mesh turned by Rz(-90deg) in the camera frame overlays as the image rotated CCW by 90 degrees
    t = template()
    v = torch.tensor(np.array(t.rest_vertices()), dtype=torch.float32)
    f = np.array(t.faces)
    blank = Image.new("RGB", (64, 64))
    a = np.asarray(overlay(blank, v, f)).astype(int)
    rz = torch.tensor([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    b = np.asarray(overlay(blank, v @ rz.T, f)).astype(int)
    diff = np.abs(np.rot90(a, 1, axes=(0, 1)) - b)
    assert (diff > 40).mean() < 0.005  # equal up to antialiased edge pixels
    assert (np.abs(a - b) > 40).mean() > 0.05  # and not because the overlay is rotation-symmetric


def test_export_rejects_unknown_suffix(tmp_path):
    with pytest.raises(UsageError, match="unknown mesh format"):
        export_mesh(np.zeros((3, 3)), np.array([[0, 1, 2]]), tmp_path / "m.stl")


def test_integer_downsizing_matches_the_data_loader(tmp_path):
    # a 64 px image read at 16 px: the 4x4 block means of the 8-bit pixels, as eqhand.data's loader gives
    arr = np.random.default_rng(1).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    Image.fromarray(arr).save(tmp_path / "x.png")
    tensor, _, _ = load_image(tmp_path / "x.png", 16)
    expected = torch.from_numpy(arr.reshape(16, 4, 16, 4, 3).mean(axis=(1, 3)) / 255.0).permute(2, 0, 1).float()
    torch.testing.assert_close(tensor, expected, rtol=0, atol=1e-6)


def test_output_folder_rules(checkpoint, tmp_path):
    img = tmp_path / "hand.png"
    varied(16, seed=1).save(img)
    out = tmp_path / "out"
    predict(checkpoint, [img], out, formats=["ply"], with_overlay=False)
    predict(checkpoint, [img], out, formats=["ply"], with_overlay=False)  # its own file: replaced again
    (out / "notes.ply").write_text("the user's")
    (out / ".hand.ply.k1ll3d.tmp").write_bytes(b"")  # a killed write of predict's own file
    (out / ".notes.ply.x.tmp").write_text("a user's hidden file")
    other = tmp_path / "notes.png"
    varied(16, seed=2).save(other)
    with pytest.raises(FileExistsError, match="did not write and would replace.*notes.ply.*--force"):
        predict(checkpoint, [other], out, formats=["ply"], with_overlay=False)
    assert (out / "notes.ply").read_text() == "the user's"
    assert not (out / ".hand.ply.k1ll3d.tmp").exists() and (out / ".notes.ply.x.tmp").exists()
    predict(checkpoint, [other], out, formats=["ply"], with_overlay=False, force=True)
    assert (out / "notes.ply").read_bytes() != b"the user's"


def test_big_images_refused_from_the_header_unless_allowed(checkpoint, tmp_path):
    from eqhand.errors import ResourceLimitError

    img = tmp_path / "wide.png"
    varied(300, 200).save(img)
    with pytest.raises(ResourceLimitError, match=r"300x200 .*--max-pixels 60000"):
        predict(checkpoint, [img], tmp_path / "o", max_pixels=59_999)
    recs, _ = predict(checkpoint, [img], tmp_path / "o", max_pixels=60_000)
    with Image.open(recs[0]["overlay"]) as ov:
        assert ov.size == (256, 256)


def test_batches_give_the_same_meshes(checkpoint, tmp_path):
    paths = []
    for i in range(3):
        paths.append(tmp_path / f"h{i}.png")
        Image.fromarray(np.random.default_rng(i).integers(0, 256, (16, 16, 3), dtype=np.uint8)).save(paths[-1])
    one = predict(checkpoint, paths, tmp_path / "a", formats=["obj"], with_overlay=False, batch_size=1)
    three = predict(checkpoint, paths, tmp_path / "b", formats=["obj"], with_overlay=False, batch_size=3)
    for a, b in zip(one[0], three[0]):
        va = trimesh.load(a["meshes"][0], process=False).vertices
        vb = trimesh.load(b["meshes"][0], process=False).vertices
        np.testing.assert_allclose(va, vb, rtol=0, atol=1e-4)
