"""The refused inputs of issue 14, as a table: each probe runs the real CLI in its own process and
must end in its expected exit status (2 = the user's to fix, 0 = correct behaviour; never 1, a bug)
with a first stderr line that names the problem.

All probes run in one batch through ``cli_forkserver.py`` (one forked process per probe, torch
imported once), two at a time; none builds a model, so escnn and jax are never imported.
"""

from __future__ import annotations

import json
import os
import pickle
import re
import shutil
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
import torch

from eqhand.data.storage import generate_dataset
from eqhand.data.synthetic import SynthConfig

HERE = Path(__file__).parent
PY = sys.executable
EQHAND = str(Path(PY).with_name("eqhand"))

#: (id, cli, argv with {R} for the probe folder, expected status, regex for the first stderr line
#:  ("" for none), an extra check on the folder afterwards or None)
CASES = [
    # --- the 12 reproductions (10: eqcheck's empty batch is tested in tests/eqcheck; 11: test_train)
    ("01-predict-unwritable-out", "eqhand", ["predict", "{R}/img.png", "-o", "{R}/immutable/out", "--checkpoint",
     "{R}/nocfg.pt"], 2, r"eqhand: error: -o .*immutable/out: cannot write there", None),
    ("02-predict-8000px", "eqhand", ["predict", "{R}/big.png", "-o", "{R}/o2", "--checkpoint", "{R}/nocfg.pt"], 2,
     r"eqhand: error: .*big.png is 8000x8000 \(64.0 megapixels\), more than the limit .*--max-pixels 64000000", None),
    ("02b-predict-8000px-allowed", "eqhand", ["predict", "{R}/big.png", "-o", "{R}/o2b", "--checkpoint", "{R}/nocfg.pt",
     "--max-pixels", "64000000"], 2, r"eqhand: error: .*nocfg.pt is not a usable eqhand checkpoint", None),
    ("04a-device-cuda-without-gpu", "eqhand", ["predict", "{R}/img.png", "-o", "{R}/o4", "--device", "cuda"], 2,
     r"eqhand: error: --device cuda: this machine has no usable CUDA GPU", None),
    ("04b-device-bogus", "eqhand", ["predict", "{R}/img.png", "-o", "{R}/o4", "--device", "bogus"], 2,
     r"eqhand: error: --device 'bogus' is not a torch device name; expected cpu, cuda or cuda:N", None),
    ("05-set-mistyped", "eqhand", ["train", "--model", "emlp", "--data", "{R}/ds", "--out", "{R}/r5", "--set",
     'epochs="abc"'], 2, r'eqhand: error: --set epochs="abc": wrong type; expected a JSON int; found a str', None),
    ("06-checkpoint-without-configs", "eqhand", ["eval", "{R}/nocfg.pt", "--data", "{R}/ds"], 2,
     r"eqhand: error: .*nocfg.pt is not a usable eqhand checkpoint: missing key\(s\) \['model_config', 'train_config'\]",
     None),
    ("07-synth-out-is-a-file", "eqhand", ["data", "synth", "--out", "{R}/afile.txt", "--n-train", "1", "--n-val", "1"],
     2, r"eqhand: error: --out .*afile.txt is a file; expected a folder", None),
    ("08a-check-manifest-without-samples", "eqhand", ["data", "check", "--data", "{R}/ds_nosamples"], 2,
     r"problem: .*train/manifest.json key 'samples': expected a list, found no such key", None),
    ("08b-check-entry-without-png-hash", "eqhand", ["data", "check", "--data", "{R}/ds_nohash"], 2,
     r"problem: .*val/manifest.json samples\[0\] key 'png_sha256': expected a str, it is missing", None),
    ("08c-check-split-without-dir", "eqhand", ["data", "check", "--data", "{R}/ds_nodir"], 2,
     r"problem: .*dataset.json: split 'train': 'dir' is None, expected the split's folder name", None),
    ("08d-train-on-damaged-manifest", "eqhand", ["train", "--model", "mlp", "--data", "{R}/ds_nosamples", "--out",
     "{R}/r8"], 2, r"eqhand: error: .*train/manifest.json key 'samples': expected a list", "no:r8"),
    ("09-eqcheck-report-random-bytes", "eqcheck", ["report", "--results", "{R}/random.bin", "--out", "{R}/rep"], 2,
     r"eqcheck report: .*random.bin is not a results JSON \(not UTF-8 text\)", None),
    ("12a-clean-refuses-user-file", "eqhand", ["data", "synth", "--out", "{R}/ds_notes", "--n-train", "1", "--n-val",
     "1", "--size", "16", "--workers", "1", "--clean", "--no-progress"], 2,
     r"eqhand: error: --clean refused: .*ds_notes holds 1 file\(s\) the generator did not write \(NOTES.txt\)",
     "kept:ds_notes/NOTES.txt"),
    ("12b-clean-force-keeps-user-file", "eqhand", ["data", "synth", "--out", "{R}/ds_notes2", "--n-train", "1",
     "--n-val", "1", "--size", "16", "--workers", "1", "--clean", "--force", "--no-progress"], 0, "",
     "kept:ds_notes2/NOTES.txt"),
    # --- the misleading messages
    ("m2-predict-out-is-a-file", "eqhand", ["predict", "{R}/img.png", "-o", "{R}/afile.txt"], 2,
     r"eqhand: error: -o .*afile.txt is a file; expected a folder", None),
    ("m3-train-data-is-a-file", "eqhand", ["train", "--model", "mlp", "--data", "{R}/afile.txt", "--out", "{R}/rm3"], 2,
     r"eqhand: error: train: .*afile.txt is a file; expected a dataset folder", "no:rm3"),
    ("m4-train-data-is-a-split", "eqhand", ["train", "--model", "mlp", "--data", "{R}/ds/train", "--out", "{R}/rm4"], 2,
     r"eqhand: error: train: .*ds/train is one split of a dataset, not the dataset folder; pass its parent: .*ds$",
     "no:rm4"),
    ("m5-check-missing-folder", "eqhand", ["data", "check", "--data", "{R}/nowhere"], 2,
     r"eqhand: error: data check: the dataset folder .*nowhere does not exist", None),
    ("m6-eval-negative-limit", "eqhand", ["eval", "{R}/nocfg.pt", "--data", "{R}/ds", "--limit", "-1"], 2,
     r"eqhand: error: --limit -1: out of range; expected an integer >= 1", None),
    ("m7-unsafe-checkpoint", "eqhand", ["eval", "{R}/evil.pt", "--data", "{R}/ds"], 2,
     r"eqhand: error: refused .*evil.pt: it holds pickled Python objects", "no-weights-only-advice"),
    ("s4-train-bad-data-leaves-no-run-folder", "eqhand", ["train", "--model", "mlp", "--data", "{R}/nowhere",
     "--out", "{R}/never"], 2, r"eqhand: error: train: the dataset folder .*nowhere does not exist", "no:never"),
    # --- more probes
    ("x01-predict-not-an-image", "eqhand", ["predict", "{R}/afile.txt", "-o", "{R}/ox1"], 2,
     r"eqhand: error: .*afile.txt is not an image file Pillow can read", None),
    ("x02-predict-missing-image", "eqhand", ["predict", "{R}/missing.png", "-o", "{R}/ox2"], 2,
     r"eqhand: error: image not found: .*missing.png", None),
    ("x03-eval-truncated-checkpoint", "eqhand", ["eval", "{R}/truncated.pt", "--data", "{R}/ds"], 2,
     r"eqhand: error: cannot load .*truncated.pt as a checkpoint", None),
    ("x04-eval-folder-without-checkpoint", "eqhand", ["eval", "{R}/ds", "--data", "{R}/ds"], 2,
     r"eqhand: error: no checkpoint in directory", None),
    ("x05-train-zero-epochs", "eqhand", ["train", "--model", "mlp", "--data", "{R}/ds", "--epochs", "0"], 2,
     r"eqhand: error: invalid training settings: .*epochs must be > 0", None),
    ("x06-set-without-equals", "eqhand", ["train", "--model", "mlp", "--data", "{R}/ds", "--set", "nonsense"], 2,
     r"eqhand: error: --set expects KEY=VALUE", None),
    ("x07-set-unknown-key", "eqhand", ["train", "--model", "mlp", "--data", "{R}/ds", "--set", "bogus=1"], 2,
     r"eqhand: error: --set bogus=...: no training setting 'bogus'", None),
    ("x08-synth-negative-count", "eqhand", ["data", "synth", "--out", "{R}/ox8", "--n-train", "-1"], 2,
     r"eqhand: error: n_train and n_val must be >= 0", None),
    ("x09-synth-size-too-small", "eqhand", ["data", "synth", "--out", "{R}/ox9", "--size", "0"], 2,
     r"eqhand: error: invalid synth option: SynthConfig.size must be", None),
    ("x10-check-a-split-folder", "eqhand", ["data", "check", "--data", "{R}/ds/val"], 2,
     r"eqhand: error: data check: .*ds/val is one split of a dataset", None),
    ("x11-synth-into-a-foreign-folder", "eqhand", ["data", "synth", "--out", "{R}/foreign", "--n-train", "1"], 2,
     r"eqhand: error: .*foreign is not empty and is not an eqhand dataset", "kept:foreign/thesis.tex"),
    ("x12-predict-batch-size-zero", "eqhand", ["predict", "{R}/img.png", "-o", "{R}/ox12", "--batch-size", "0"], 2,
     r"eqhand: error: --batch-size 0: out of range", None),
    ("x13-predict-would-replace-a-user-file", "eqhand", ["predict", "{R}/img.png", "-o", "{R}/userdir", "--formats",
     "ply", "--no-overlay", "--checkpoint", "{R}/nocfg.pt"], 2,
     r"eqhand: error: -o .*userdir already holds 1 file\(s\) that eqhand predict did not write .*\(img.ply\)",
     "kept:userdir/img.ply"),
    ("x14-eval-missing-checkpoint", "eqhand", ["eval", "{R}/missing.pt", "--data", "{R}/ds"], 2,
     r"eqhand: error: checkpoint not found", None),
    ("x15-no-command", "eqhand", [], 2, r"usage: eqhand", None),
    ("x16-check-corrupt-dataset-json", "eqhand", ["data", "check", "--data", "{R}/ds_badjson"], 2,
     r"problem: .*dataset.json is not valid JSON", None),
    ("x18-train-settings-the-model-refuses", "eqhand", ["train", "--model", "mlp", "--data", "{R}/ds", "--image-size",
     "7", "--out", "{R}/rx18", "--no-progress"], 2,
     r"eqhand: error: cannot build model 'mlp' with these settings: .*image_size", "no:rx18"),
    ("x19-eval-checkpoint-of-an-unknown-model", "eqhand", ["eval", "{R}/unknown.pt", "--data", "{R}/ds"], 2,
     r"eqhand: error: unknown model 'nope'", None),
    ("x20-train-would-replace-a-user-log", "eqhand", ["train", "--model", "mlp", "--data", "{R}/ds", "--out",
     "{R}/userrun", "--epochs", "1"], 2,
     r"eqhand: error: --out .*userrun already holds 1 file\(s\) that eqhand train did not write .*\(log.jsonl\)",
     "kept:userrun/log.jsonl"),
    ("x21-train-out-is-a-file", "eqhand", ["train", "--model", "mlp", "--data", "{R}/ds", "--out", "{R}/afile.txt"],
     2, r"eqhand: error: --out .*afile.txt is a file; expected a folder", None),
    ("x17-clean-a-dataset-of-its-own", "eqhand", ["data", "synth", "--out", "{R}/ds_clean", "--n-train", "1", "--n-val",
     "1", "--size", "16", "--workers", "1", "--clean", "--no-progress"], 0, "", None),
]


def _png_header_only(path: Path, w: int, h: int) -> None:
    """A PNG whose header says w x h (the pixel data is a stub): enough for a refusal that must come
    before decoding."""
    def chunk(t: bytes, d: bytes) -> bytes:
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64))
                     + chunk(b"IEND", b""))


class _Evil:
    def __reduce__(self):
        return (print, ("this must never run",))


def _immutable(folder: Path) -> bool:
    folder.mkdir()
    try:
        subprocess.run(["chattr", "+i", str(folder)], check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        return False
    return True


def _make_probe_folder(R: Path) -> dict:
    from PIL import Image

    cfg = SynthConfig(size=16)
    generate_dataset(R / "ds", n_train=1, n_val=1, seed=0, config=cfg, workers=1, progress=False)
    for name in ("ds_nosamples", "ds_nohash", "ds_nodir", "ds_badjson", "ds_notes", "ds_notes2", "ds_clean"):
        shutil.copytree(R / "ds", R / name)
    m = json.loads((R / "ds_nosamples" / "train" / "manifest.json").read_text())
    del m["samples"]
    (R / "ds_nosamples" / "train" / "manifest.json").write_text(json.dumps(m))
    m = json.loads((R / "ds_nohash" / "val" / "manifest.json").read_text())
    del m["samples"][0]["png_sha256"]
    (R / "ds_nohash" / "val" / "manifest.json").write_text(json.dumps(m))
    d = json.loads((R / "ds_nodir" / "dataset.json").read_text())
    del d["splits"]["train"]["dir"]
    (R / "ds_nodir" / "dataset.json").write_text(json.dumps(d))
    (R / "ds_badjson" / "dataset.json").write_text('{"splits": ')
    for name in ("ds_notes", "ds_notes2"):
        (R / name / "NOTES.txt").write_text("the user's notes")
    (R / "foreign").mkdir()
    (R / "foreign" / "thesis.tex").write_text("precious")
    (R / "userdir").mkdir()
    (R / "userdir" / "img.ply").write_text("the user's own mesh")
    (R / "userrun").mkdir()
    (R / "userrun" / "log.jsonl").write_text("the user's own log")
    (R / "afile.txt").write_text("a plain file")
    (R / "random.bin").write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    Image.new("RGB", (16, 16), (200, 120, 90)).save(R / "img.png")
    _png_header_only(R / "big.png", 8000, 8000)
    torch.save({"format": 1, "model": {}, "epoch": 1, "global_step": 1, "topology_hash": "h", "metrics": {},
                "best": {}, "extra": {}}, R / "nocfg.pt")
    torch.save({"format": 1, "model": {}, "x": _Evil()}, R / "evil.pt", pickle_protocol=pickle.DEFAULT_PROTOCOL)
    from eqhand.checkpoint import save_checkpoint

    save_checkpoint(R / "unknown.pt", model=torch.nn.Linear(1, 1), model_config={"name": "nope", "preset": "small",
                    "overrides": {}}, topology_hash="x", epoch=1, train_config={"image_size": 16})
    good = R / "nocfg.pt"
    (R / "truncated.pt").write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    if not _immutable(R / "immutable"):  # root ignores permissions; without chattr use a read-only tree
        (R / "immutable").rmdir()
        (R / "immutable").symlink_to("/sys")
    return {}


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    R = tmp_path_factory.mktemp("probes")
    _make_probe_folder(R)
    cases = []
    for cid, cli, argv, *_ in CASES:
        cases.append({"id": cid, "cli": cli, "argv": [a.replace("{R}", str(R)) for a in argv], "cwd": str(R),
                      "env": {"EQHAND_DEBUG": "", "CUDA_VISIBLE_DEVICES": ""}})
    t0 = time.perf_counter()
    env = {**os.environ, "CUDA_VISIBLE_DEVICES": ""}
    env.pop("EQHAND_DEBUG", None)
    proc = subprocess.run([PY, str(HERE / "cli_forkserver.py"), "2"], input="".join(json.dumps(c) + "\n" for c in cases),
                          capture_output=True, text=True, timeout=600, env=env)
    wall = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = {r["id"]: r for r in map(json.loads, proc.stdout.splitlines())}
    print(f"\n{len(results)} CLI probes in {wall:.1f} s (forked, 2 at a time)")
    yield R, results
    subprocess.run(["chattr", "-i", str(R / "immutable")], capture_output=True)


@pytest.mark.parametrize("cid, cli, argv, status, first_line, extra", CASES, ids=[c[0] for c in CASES])
def test_probe(probes, cid, cli, argv, status, first_line, extra):
    R, results = probes
    r = results[cid]
    err_lines = r["stderr"].splitlines()
    first = err_lines[0] if err_lines else ""
    assert r["rc"] == status, f"{cid}: exit {r['rc']}, expected {status}\nstderr: {r['stderr'][-2000:]}"
    assert "Traceback" not in r["stderr"], r["stderr"]
    assert r["heavy_imports"] == [], f"{cid} imported {r['heavy_imports']} (no probe builds a model)"
    if first_line:
        assert re.search(first_line, first), f"{cid}: first stderr line {first!r} does not match {first_line!r}"
        if first.startswith("eqhand: error"):
            assert len([ln for ln in err_lines if ln.startswith("eqhand:")]) == 1  # one line
    if extra == "no-weights-only-advice":
        assert "weights_only" not in r["stderr"]
    elif extra and extra.startswith("no:"):
        assert not (R / extra[3:]).exists(), f"{cid} left {extra[3:]} behind"
    elif extra and extra.startswith("kept:"):
        assert (R / extra[5:]).is_file(), f"{cid} deleted the user's {extra[5:]}"


def test_a_bug_is_one_line_with_status_1_and_a_traceback_only_under_debug(capsys):
    from eqhand.errors import report_error

    assert report_error("eqhand", KeyError("model_config"), debug=False) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("eqhand: internal error (a bug, please report it")
    assert "KeyError" in err[0] and "--debug" in err[0]
    with pytest.raises(KeyError):
        report_error("eqhand", KeyError("model_config"), debug=True)
    assert report_error("eqhand", ValueError("some library's own ValueError"), debug=False) == 1  # not a user error
    capsys.readouterr()


def test_synth_streams_a_billion_tasks_and_ctrl_c_says_how_to_resume(tmp_path):
    """Probe 3: samples appear at once and memory stays flat; then Ctrl-C names the real way to resume."""
    import signal

    out = tmp_path / "huge"
    # The child must get SIGINT's default disposition: a test session started in the background
    # (``cmd &`` in a non-interactive shell, as CI may) inherits SIGINT *ignored*, the child would
    # inherit that, Python then installs no KeyboardInterrupt handler, and Ctrl-C is a no-op (the
    # child kept generating: seen, with the stacks PYTHONFAULTHANDLER + SIGABRT print below). A
    # handled signal is reset to the default by exec, an ignored one is not: so install a handler
    # in this process while the child starts (no preexec_fn: it forks, which JAX warns about).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen([EQHAND, "data", "synth", "--out", str(out), "--n-train", "1000000000", "--n-val",
                                 "1", "--size", "16", "--workers", "1", "--no-progress"], stderr=subprocess.PIPE,
                                text=True, env=dict(os.environ, PYTHONFAULTHANDLER="1"))
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (out / "train" / "00002.npz").exists():
            time.sleep(0.2)
        assert (out / "train" / "00002.npz").exists(), "no sample written"
        rss_kb = int(re.search(r"VmRSS:\s+(\d+)", Path(f"/proc/{proc.pid}/status").read_text()).group(1))
        assert rss_kb < 600_000, f"synth of 10^9 hands holds {rss_kb / 1024:.0f} MB"
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGABRT)
            _, err = proc.communicate(timeout=60)
            pytest.fail(f"eqhand data synth did not exit within 60 s of Ctrl-C; its stacks:\n{err[-6000:]}")
    assert proc.returncode == 130
    assert "rerun the same command to resume" in err and "--resume" not in err
