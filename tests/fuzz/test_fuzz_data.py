"""Fuzz: split manifests (``read_split_manifest``), the root ``dataset.json`` (``verify_dataset``),
Ge et al.'s ``params.mat`` / ``pose_gt.mat`` and OBJ meshes (``RealWorldDataset``, ``read_obj``):
damaged input gives a result or an :class:`eqhand.errors.EqhandError`, nothing else."""

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from eqhand.data.realworld import RealWorldDataset, read_obj
from eqhand.data.storage import generate_dataset, read_split_manifest
from eqhand.data.synthetic import SynthConfig
from eqhand.data.verification import verify_dataset
from eqhand.errors import EqhandError
from fuzzing import FUZZ, damaged_bytes, json_values, mutated


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz") / "ds"
    generate_dataset(root, n_train=1, n_val=1, seed=0, config=SynthConfig(size=16), workers=1, progress=False)
    return root


def _copy(dataset) -> Path:
    where = Path(tempfile.mkdtemp(prefix="eqhand-fuzz-"))
    shutil.copytree(dataset, where / "ds")
    return where / "ds"


@FUZZ
@given(data=st.data())
def test_split_manifest(dataset, data):
    valid = json.loads((dataset / "val" / "manifest.json").read_text())
    manifest = data.draw(st.one_of(mutated(valid), json_values))
    root = _copy(dataset)
    try:
        (root / "val" / "manifest.json").write_text(json.dumps(manifest))
        try:
            m = read_split_manifest(root / "val")
        except EqhandError:
            return
        assert isinstance(m["samples"], list) and all(isinstance(e["stem"], str) for e in m["samples"])
        problems, _ = verify_dataset(root)  # a loadable but altered manifest: reported, not a crash
        assert isinstance(problems, list)
    finally:
        shutil.rmtree(root.parent)


@FUZZ
@given(data=st.data())
def test_root_manifest(dataset, data):
    valid = json.loads((dataset / "dataset.json").read_text())
    raw = data.draw(st.one_of(mutated(valid).map(lambda d: json.dumps(d).encode()),
                              damaged_bytes(json.dumps(valid).encode())))
    root = _copy(dataset)
    try:
        (root / "dataset.json").write_bytes(raw)
        try:
            problems, summary = verify_dataset(root, check_rotations=True)
        except EqhandError:
            return
        assert isinstance(problems, list) and isinstance(summary, dict)
    finally:
        shutil.rmtree(root.parent)


def _mat_bytes(variables: dict) -> bytes:
    import io

    import scipy.io

    buf = io.BytesIO()
    scipy.io.savemat(buf, variables)
    return buf.getvalue()


_numeric = st.one_of(
    st.integers(0, 4).flatmap(lambda n: st.sampled_from([(n, 4), (n, 21, 3), (n,), (1, n), (n, 3)])).map(
        lambda shape: np.ones(shape)),
    st.floats(allow_nan=True).map(lambda x: np.full((2, 4), x)),
)
_strings = st.lists(st.text(max_size=6), max_size=3).map(lambda xs: np.array(xs, dtype=object).reshape(1, -1))


@st.composite
def _mat_files(draw, strings_everywhere: bool):
    keys = draw(st.lists(st.sampled_from(["image_path", "cam_param", "bbox", "pose_gt", "other"]), unique=True))
    variables = {k: draw(st.one_of(_numeric, _strings) if strings_everywhere or k == "image_path" else _numeric)
                 for k in keys}
    raw = _mat_bytes(variables) if variables else b""
    return draw(st.one_of(st.just(raw), damaged_bytes(raw)))


@FUZZ
@given(params=_mat_files(strings_everywhere=False), pose=_mat_files(strings_everywhere=False))
def test_params_and_pose_gt_mat(params, pose):
    _load_real_world(params, pose)


@FUZZ
@given(params=_mat_files(strings_everywhere=True), pose=_mat_files(strings_everywhere=True))
def test_params_and_pose_gt_mat_with_mistyped_variables(params, pose):
    _load_real_world(params, pose)


def _load_real_world(params: bytes, pose: bytes) -> None:
    root = Path(tempfile.mkdtemp(prefix="eqhand-fuzz-"))
    try:
        (root / "images").mkdir()
        (root / "params.mat").write_bytes(params)
        (root / "pose_gt.mat").write_bytes(pose)
        try:
            ds = RealWorldDataset(root, meshes=False)
        except EqhandError:
            return
        assert len(ds) >= 0
    finally:
        shutil.rmtree(root)


_obj_lines = st.lists(st.one_of(
    st.tuples(st.floats(allow_nan=True, width=32), st.floats(width=32), st.floats(width=32)).map(
        lambda v: "v %r %r %r" % v),
    st.lists(st.integers(-3, 6), min_size=1, max_size=5).map(lambda ix: "f " + " ".join(map(str, ix))),
    st.text(max_size=12)), max_size=12)


@FUZZ
@given(lines=_obj_lines, raw=st.binary(max_size=64), use_raw=st.booleans())
def test_obj(lines, raw, use_raw):
    root = Path(tempfile.mkdtemp(prefix="eqhand-fuzz-"))
    try:
        p = root / "m.obj"
        if use_raw:
            p.write_bytes(raw)
        else:
            p.write_bytes(("\n".join(lines) + "\n").encode("utf-8", "surrogatepass"))
        try:
            v, f = read_obj(p)
        except EqhandError:
            return
        assert v.ndim == 2 and v.shape[1] == 3 and f.ndim == 2 and f.shape[1] == 3
        assert (f.size == 0) or (f.min() >= 0 and f.max() < len(v))
    finally:
        shutil.rmtree(root)
