import numpy as np
import pytest
import torch

from eqhand.data.dataset import SAMPLE_KEYS, SynthDataset, make_loader, make_synthetic, open_dataset
from eqhand.data.errors import DataError, DataFileError
from eqhand.data.storage import generate_dataset
from eqhand.data.synthetic import SynthConfig


@pytest.fixture(scope="module")
def synth_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds") / "synth"
    generate_dataset(root, n_train=2, n_val=2, seed=0, config=SynthConfig(size=32), workers=1, progress=False)
    return root


def test_sample_dict_matches_the_conventions(synth_root):
    ds = SynthDataset(synth_root / "val")
    assert len(ds) == 2
    s = ds[1]
    assert set(s) == set(SAMPLE_KEYS)
    assert s["image"].shape == (3, 32, 32) and s["image"].dtype == torch.float32
    assert 0 <= s["image"].min() and s["image"].max() <= 1
    assert s["mask"].dtype == torch.bool and s["mask"].shape == (32, 32)
    for key, shape in (("vertices", (954, 3)), ("vertices_cam", (954, 3)), ("joints3d", (21, 3)),
                       ("joints2d", (21, 2)), ("K", (3, 3)), ("root", (3,))):
        assert s[key].shape == shape and s[key].dtype == torch.float32
    assert isinstance(s["rotation_deg"], float) and s["index"] == 1
    assert ds.metadata(1)["stem"] == "00001"
    with pytest.raises(IndexError):
        ds[5]
    assert isinstance(open_dataset(synth_root / "train"), SynthDataset)
    cached = SynthDataset(synth_root / "val", cache=True)
    # exact by construction: a stored copy read back
    assert torch.equal(cached[1]["image"], s["image"]) and torch.equal(cached[1]["image"], s["image"])
    with pytest.raises(DataFileError, match="dataset root"):
        open_dataset(synth_root)


def test_downsampling_is_exact_block_averaging_and_commutes_with_rot90(synth_root):
    full = SynthDataset(synth_root / "val")[0]
    small = SynthDataset(synth_root / "val", size=8)[0]
    expect = full["image"].reshape(3, 8, 4, 8, 4).mean(dim=(2, 4))
    assert torch.allclose(small["image"], expect, atol=1e-6)
    assert small["mask"].shape == (8, 8)
    K = small["K"].double()
    assert K[0, 2] == K[1, 2] == 3.5 and torch.isclose(K[0, 0], full["K"][0, 0].double() / 4)
    j = small["joints3d"].double() + small["root"].double()
    assert torch.allclose(K[0, 0] * j[:, 0] / j[:, 2] + 3.5, small["joints2d"][:, 0].double(), atol=1e-3)
    rot = SynthDataset(synth_root / "val_rot90", size=8)[0]
    assert torch.equal(rot["image"], torch.rot90(small["image"], 1, dims=(-2, -1)))  # bit for bit
    # exact by construction: rot90 and flips move pixels, no arithmetic
    assert torch.equal(rot["mask"], torch.rot90(small["mask"], 1, dims=(-2, -1)))
    with pytest.raises(DataError, match="divide"):
        SynthDataset(synth_root / "val", size=7)


def test_make_synthetic_and_loader():
    a = make_synthetic(3, size=24, seed=1, rotation=0.0)
    b = make_synthetic(3, size=24, seed=1, rotation=0.0)
    # exact by construction: the same operations on the same values in one process
    assert all(torch.equal(a[i]["image"], b[i]["image"]) for i in range(3))
    assert a[0]["rotation_deg"] == 0.0
    turned = make_synthetic(3, size=24, seed=1, rotation=0.0, extra_rotation_deg=90.0)
    # exact by construction: rot90 and flips move pixels, no arithmetic
    assert torch.equal(turned[2]["image"], torch.rot90(a[2]["image"], 1, dims=(-2, -1)))
    assert torch.allclose(turned[2]["vertices"][:, 0], a[2]["vertices"][:, 1])
    ranged = make_synthetic(4, size=16, seed=0, rotation=(-20.0, 20.0))
    assert all(abs(ranged[i]["rotation_deg"]) <= 20 for i in range(4))
    down = make_synthetic(2, size=16, seed=0, render_size=32)
    assert down[0]["image"].shape == (3, 16, 16)
    batches = [b["index"].tolist() for b in make_loader(ranged, batch_size=2, shuffle=True, seed=3)]
    again = [b["index"].tolist() for b in make_loader(ranged, batch_size=2, shuffle=True, seed=3)]
    assert batches == again and sorted(sum(batches, [])) == [0, 1, 2, 3]
    batch = next(iter(make_loader(ranged, batch_size=4)))
    assert batch["image"].shape == (4, 3, 16, 16) and batch["vertices"].shape == (4, 954, 3)


def test_synthetic_sample_is_the_rendered_sample_dict():
    from eqhand.data.dataset import synthetic_sample

    s = synthetic_sample(0, 1, SynthConfig(size=16))
    assert s["image"].shape == (3, 16, 16) and s["image"].dtype == torch.float32 and s["mask"].shape == (16, 16)
    # exact by construction: the same operations on the same values in one process
    assert torch.equal(s["image"], make_synthetic(2, size=16, seed=0)[1]["image"])


def test_block_average_commutes_with_quarter_turns_exactly():
    import numpy as np

    from eqhand.data.resize import SizeNotDivisible, block_average_uint8, resize_images

    rng = np.random.default_rng(0)
    pixels = rng.integers(0, 256, size=(12, 12, 3), dtype=np.uint8)
    for q in range(4):
        turned = np.ascontiguousarray(np.rot90(pixels, q, axes=(0, 1)))
        # exact by construction: integer block sums (uint8 in, int64 arithmetic)
        assert np.array_equal(block_average_uint8(turned, 4), np.rot90(block_average_uint8(pixels, 4), q, axes=(0, 1)))
    with pytest.raises(SizeNotDivisible, match="must divide"):
        block_average_uint8(pixels, 5)
    # negative control: sampling every 3rd pixel (windows not centred) does not commute with a quarter turn
    sub = lambda a: a[::3, ::3]  # noqa: E731
    assert not np.array_equal(sub(np.rot90(pixels, 1, axes=(0, 1))), np.rot90(sub(pixels), 1, axes=(0, 1)))
    # float batches: avg_pool2d sums in another order after the turn, so equal up to rounding only
    x = torch.from_numpy(pixels.transpose(2, 0, 1).astype(np.float32) / 255)[None]
    turned = resize_images(torch.rot90(x, 1, dims=(-2, -1)), 4)
    assert torch.allclose(turned, torch.rot90(resize_images(x, 4), 1, dims=(-2, -1)), rtol=0, atol=1e-6)


def test_block_sums_need_no_int64_copy_of_the_image():
    """Exact integer block sums of a large 8-bit image, bit for bit, in O(output) extra memory (an
    int64 copy of the input would be 8x its bytes: most of the 8000 px predict peak before)."""
    import tracemalloc

    from eqhand.data.resize import block_sums

    a = np.random.default_rng(0).integers(0, 256, (1024, 1024, 3), dtype=np.uint8)
    ref = a.reshape(64, 16, 64, 16, 3).astype(np.int64).sum(axis=(1, 3))
    tracemalloc.start()
    try:
        out = block_sums(a, 64)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert out.dtype == np.int64 and np.array_equal(out, ref)  # exact by construction: integer arithmetic
    assert peak < a.nbytes, f"block_sums allocated {peak} bytes for a {a.nbytes}-byte image"


@pytest.mark.parametrize("ext", ["png", "npz"])
def test_a_file_whose_bytes_changed_is_refused_not_decoded(tmp_path, synth_root, ext):
    """Issue 21: one flipped bit in a sample (pixels or arrays) is refused by its manifest's SHA-256."""
    import shutil

    root = tmp_path / "copy"
    shutil.copytree(synth_root, root)
    path = root / "val" / f"00001.{ext}"
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0x04
    path.write_bytes(bytes(raw))
    ds = SynthDataset(root / "val")
    assert ds[0]["index"] == 0  # the other samples still load
    with pytest.raises(DataFileError, match=rf"00001.{ext} is damaged: its SHA-256 differs from the one its split's "
                                            r"manifest.json records"):
        ds[1]
