import hashlib
import json

import numpy as np
import pytest

from eqhand.data import storage
from eqhand.data.dataset import SynthDataset
from eqhand.data.errors import DataError, IncompleteDatasetError
from eqhand.data.storage import generate_dataset
from eqhand.data.verification import verify_dataset
from eqhand.data.synthetic import SynthConfig

CFG = SynthConfig(size=32)


def _digest(root):
    h = hashlib.sha256()
    files = sorted(p for p in root.rglob("*") if p.is_file())
    for p in files:
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest(), len(files)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    root = tmp_path_factory.mktemp("ref") / "synth"
    meta = generate_dataset(root, n_train=3, n_val=2, seed=0, config=CFG, workers=1, progress=False)
    return root, meta


def test_layout_and_manifests(reference):
    root, meta = reference
    assert meta["splits"]["val_rot45"]["n"] == 16 and meta["splits"]["train"]["n"] == 3
    top = json.loads((root / "dataset.json").read_text())
    assert top["seed"] == 0 and top["generator_version"] and len(top["topology_hash"]) == 64
    assert "elapsed_s" not in top  # no times on disk: same seed, same bytes
    m = json.loads((root / "val_rot90" / "manifest.json").read_text())
    assert [e["stem"] for e in m["samples"]] == ["00000", "00001"]
    assert {p.suffix for p in (root / "train").iterdir()} == {".png", ".npz", ".json"}
    problems, summary = verify_dataset(root)
    assert problems == [] and summary["rotation_mismatches"] == 0 and summary["rotation_pairs_checked"] == 14


def test_same_seed_same_bytes_any_number_of_workers(reference, tmp_path):
    root, _ = reference
    again = tmp_path / "again"
    generate_dataset(again, n_train=3, n_val=2, seed=0, config=CFG, workers=2, progress=False)
    assert _digest(again) == _digest(root)
    other = tmp_path / "other"
    generate_dataset(other, n_train=3, n_val=2, seed=1, config=CFG, workers=1, progress=False)
    assert _digest(other)[0] != _digest(root)[0]


def test_interrupted_run_leaves_nothing_loadable_and_resumes_to_the_same_bytes(reference, tmp_path, monkeypatch):
    root, _ = reference
    out = tmp_path / "interrupted"
    real_write = storage.atomic_write_bytes
    calls = {"n": 0}

    def crashing_write(path, data, durable=False):
        calls["n"] += 1
        if calls["n"] == 8:  # in the middle of a sample: its PNG is written, its NPZ is not
            tmp = path.with_name(f".{path.name}.tmp-999")
            tmp.write_bytes(data[: len(data) // 2])  # a half-written temporary file
            raise KeyboardInterrupt("simulated interruption")
        real_write(path, data, durable)

    monkeypatch.setattr(storage, "atomic_write_bytes", crashing_write)
    with pytest.raises(KeyboardInterrupt):
        generate_dataset(out, n_train=3, n_val=2, seed=0, config=CFG, workers=1, progress=False)
    monkeypatch.setattr(storage, "atomic_write_bytes", real_write)
    assert not (out / "dataset.json").exists()
    assert list(out.rglob(".*.tmp-*"))  # the debris of the interruption
    orphans = [p for p in out.rglob("*.png") if not p.with_suffix(".npz").exists()]
    assert orphans  # a PNG whose NPZ was never written
    with pytest.raises(IncompleteDatasetError, match="resume"):
        SynthDataset(out / "train")
    problems, _ = verify_dataset(out)
    assert problems and "did not finish" in problems[0]
    generate_dataset(out, n_train=3, n_val=2, seed=0, config=CFG, workers=1, progress=False)  # resume
    assert not list(out.rglob(".*.tmp-*"))
    assert _digest(out) == _digest(root)


def test_settings_mismatch_and_clean_restart(reference, tmp_path):
    out = tmp_path / "d"
    generate_dataset(out, n_train=1, n_val=1, seed=0, config=CFG, workers=1, progress=False)
    with pytest.raises(DataError, match="different settings.*seed.*--clean"):
        generate_dataset(out, n_train=1, n_val=1, seed=3, config=CFG, workers=1, progress=False)
    generate_dataset(out, n_train=1, n_val=1, seed=3, config=CFG, workers=1, progress=False, clean=True)
    assert json.loads((out / "dataset.json").read_text())["seed"] == 3
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    with pytest.raises(DataError, match="not an eqhand dataset"):
        generate_dataset(foreign, n_train=1, n_val=1, config=CFG, workers=1, progress=False, clean=True)
    assert (foreign / "thesis.tex").exists()


def test_verify_catches_corruption_and_broken_rotations(reference, tmp_path):
    import shutil

    from PIL import Image

    root, _ = reference
    bad = tmp_path / "bad"
    shutil.copytree(root, bad)
    p = bad / "val_rot90" / "00001.png"
    img = np.asarray(Image.open(p)).copy()
    img[3, 4] = 255 - img[3, 4]
    Image.fromarray(img).save(p)
    problems, summary = verify_dataset(bad)
    assert any("SHA-256" in s and "00001.png" in s for s in problems)
    assert any("not the exact 90-degree turn" in s for s in problems)
    assert summary["rotation_mismatches"] == 1
