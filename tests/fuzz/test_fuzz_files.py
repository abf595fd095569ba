"""Fuzz: checkpoints (dicts with missing, extra and mistyped keys; damaged bytes), images (random
bytes, truncated files, odd modes and sizes, 16-bit PNGs) and eqcheck's results JSON: a clean result
or the project's own error, never an exception from deep inside."""

import io
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

import eqhand.checkpoint as ck
from eqhand.errors import EqhandError
from eqhand.apps.predict import load_image
from fuzzing import FUZZ, damaged_bytes, json_values, mutated

sys.path.insert(0, str(Path(__file__).parents[1] / "eqhand"))
from training_standins import PlainNet  # noqa: E402

CONFIG = {"name": "standin_plain", "preset": "test", "overrides": {"width": 4}}


def _valid_checkpoint() -> dict:
    return ck.make_checkpoint(model=PlainNet(4), model_config=CONFIG, topology_hash="h", epoch=2, global_step=3,
                              train_config={"image_size": 16}, best={"epoch": 2, "value": 1.0})


_tensors = st.one_of(st.just(torch.zeros(2)), st.just(torch.ones(3, 3, dtype=torch.float64)),
                     st.just(torch.tensor([1], dtype=torch.int64)))


@st.composite
def _checkpoints(draw):
    valid = _valid_checkpoint()
    meta = {k: v for k, v in valid.items() if k not in ("model", "optimizer", "rng")}
    obj = draw(mutated(meta))
    if isinstance(obj, dict):
        model = dict(valid["model"])
        op = draw(st.sampled_from(["keep", "drop", "extra", "mistype", "reshape", "missing"]))
        name = draw(st.sampled_from(sorted(model)))
        if op == "drop":
            del model[name]
        elif op == "extra":
            model["extra.weight"] = draw(_tensors)
        elif op == "mistype":
            model[name] = draw(json_values)
        elif op == "reshape":
            model[name] = draw(_tensors)
        if op != "missing":
            obj["model"] = model
    return obj


@FUZZ
@given(obj=_checkpoints())
def test_checkpoint_dicts(obj):
    buf = Path(tempfile.mkdtemp(prefix="eqhand-fuzz-"))
    try:
        torch.save(obj, buf / "c.pt")
        try:
            loaded = ck.load_checkpoint(buf / "c.pt")
            ck.restore(loaded, PlainNet(4), model_config=loaded["model_config"], topology_hash=loaded["topology_hash"],
                       restore_rng=False)
        except EqhandError:
            return
    finally:
        shutil.rmtree(buf)


@pytest.fixture(scope="module")
def checkpoint_bytes():
    b = io.BytesIO()
    torch.save(_valid_checkpoint(), b)
    return b.getvalue()


@FUZZ
@given(data=st.data())
def test_checkpoint_bytes(checkpoint_bytes, data):
    raw = data.draw(damaged_bytes(checkpoint_bytes))
    buf = Path(tempfile.mkdtemp(prefix="eqhand-fuzz-"))
    try:
        (buf / "c.pt").write_bytes(raw)
        try:
            ck.load_checkpoint(buf / "c.pt")
        except EqhandError as exc:
            assert "weights_only" not in str(exc)
    finally:
        shutil.rmtree(buf)


_MODES = ["1", "L", "LA", "P", "PA", "I", "I;16", "F", "RGB", "RGBA", "CMYK", "YCbCr", "LAB", "RGBX"]  # HSV: no file format stores it
_FORMATS = {"PNG": ".png", "JPEG": ".jpg", "BMP": ".bmp", "TIFF": ".tif", "GIF": ".gif", "WEBP": ".webp"}


@st.composite
def _image_files(draw):
    from PIL import Image

    w, h = draw(st.integers(1, 40)), draw(st.integers(1, 40))
    mode = draw(st.sampled_from(_MODES))
    rgb = np.random.default_rng(draw(st.integers(0, 2**16))).integers(0, 256, (h, w, 3), dtype=np.uint8)
    if draw(st.booleans()) and mode in ("RGB", "RGBA"):  # 16 bits per channel, written by hand
        return _png16(rgb.astype(np.uint16) * 257, alpha=mode == "RGBA"), ".png"
    img = Image.fromarray(rgb).convert("RGB").convert(mode) if mode not in ("I;16",) else \
        Image.fromarray((rgb[..., 0].astype(np.uint16) * 257))
    fmt = draw(st.sampled_from(sorted(_FORMATS)))
    buf = io.BytesIO()
    try:
        img.save(buf, format=fmt)
    except (OSError, ValueError, KeyError):  # this format cannot store this mode: TIFF stores nearly all
        buf, fmt = io.BytesIO(), "TIFF"
        img.save(buf, format=fmt)
    raw = buf.getvalue()
    if draw(st.booleans()):
        raw = draw(damaged_bytes(raw))
    return raw, _FORMATS[fmt]


def _png16(a: np.ndarray, alpha: bool) -> bytes:
    import struct
    import zlib

    if alpha:
        a = np.concatenate([a, np.full(a.shape[:2] + (1,), 65535, np.uint16)], axis=2)
    h, w, c = a.shape

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    rows = b"".join(b"\0" + a[i].astype(">u2").tobytes() for i in range(h))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 6 if alpha else 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


@FUZZ
@given(f=_image_files(), size=st.sampled_from([8, 16]))
def test_images(f, size):
    raw, suffix = f
    buf = Path(tempfile.mkdtemp(prefix="eqhand-fuzz-"))
    try:
        p = buf / f"x{suffix}"
        p.write_bytes(raw)
        try:
            tensor, square, notices = load_image(p, size)
        except EqhandError:
            return
        assert tensor.shape == (3, size, size) and tensor.dtype == torch.float32
        assert torch.isfinite(tensor).all() and 0.0 <= float(tensor.min()) and float(tensor.max()) <= 1.0
        assert square.mode == "RGB" and square.size[0] == square.size[1]
    finally:
        shutil.rmtree(buf)


def test_a_16_bit_rgb_png_gets_a_notice(tmp_path):
    p = tmp_path / "deep.png"
    deep = (40000 + 64 * np.arange(8 * 8 * 3)).reshape(8, 8, 3).astype(np.uint16)  # not one value: predict refuses those
    p.write_bytes(_png16(deep, alpha=False))
    _, _, notices = load_image(p, 8)
    assert any("16 bits per channel" in n for n in notices), notices
    p8 = tmp_path / "flat.png"
    from PIL import Image

    Image.fromarray(np.arange(8 * 8 * 3, dtype=np.uint8).reshape(8, 8, 3)).save(p8)
    assert not any("16 bits" in n for n in load_image(p8, 8)[2])  # the negative control


@FUZZ
@given(data=st.data())
def test_results_json_through_the_eqcheck_cli(data):
    from eqcheck.cli import main

    valid = {"schema": "eqcheck.results/1", "checks": []}
    raw = data.draw(st.one_of(
        mutated(valid).map(lambda d: json.dumps(d).encode()),
        json_values.map(lambda d: json.dumps(d).encode()),
        damaged_bytes(json.dumps(valid).encode()),
        st.binary(max_size=256)))
    buf = Path(tempfile.mkdtemp(prefix="eqhand-fuzz-"))
    try:
        (buf / "r.json").write_bytes(raw)
        assert main(["report", "--results", str(buf / "r.json"), "--out", str(buf / "rep")]) in (0, 2)
    finally:
        shutil.rmtree(buf)
