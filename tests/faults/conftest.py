"""The fault suite's fixtures (issue 21): a fork server that runs the real CLIs, a tiny world built
through them once per session (dataset, trained run, predictions, evaluation, tables, grid, report),
and a 2 MB tmpfs.

Two forms: ``fast`` (the default, collected by ``make verify``: one random point or position per
case) and ``thorough`` (``make faults``, i.e. ``EQHAND_FAULTS=thorough``: several). The random points
are drawn from a seeded generator (``EQHAND_FAULTS_SEED``, default 0), so a failure can be replayed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).parent
SRC = HERE.parent.parent / "src"
THOROUGH = os.environ.get("EQHAND_FAULTS", "fast") == "thorough"
SEED = int(os.environ.get("EQHAND_FAULTS_SEED", "0"))
#: Random points per case: kill times, flipped positions.
POINTS = 4 if THOROUGH else 1

#: The tiny model every training case uses (a baseline: no escnn, no jax; a checkpoint of ~0.3 MB).
TINY_MODEL = json.dumps({"channels": 4, "num_blocks": 2, "encoder_widths": [16], "latent": 16,
                         "reshaper_hidden": [16], "decoder_hidden": [8]}, separators=(",", ":"))
EPOCHS = 4
TRAIN_OPTS = ["--image-size", "32", "--batch-size", "2", "--epochs", str(EPOCHS), "--no-progress",
              "--set", f"model_overrides={TINY_MODEL}"]
SYNTH_OPTS = ["--n-train", "4", "--n-val", "1", "--size", "32", "--workers", "1", "--no-progress"]


@dataclasses.dataclass
class Result:
    """What one command line did: exit status (``-9`` when killed), its output and its time."""

    argv: list[str]
    rc: int
    stdout: str
    stderr: str
    seconds: float

    def lines(self) -> list[str]:
        return [line for line in self.stderr.splitlines() if line.strip()]

    def one_error_line(self) -> str:
        """The single stderr line of a refused command (asserting there is exactly one)."""
        lines = self.lines()
        assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{self.stderr}"
        return lines[0]

    def ok(self) -> Result:
        assert self.rc == 0, f"`{' '.join(self.argv)}` exited {self.rc}:\n{self.stderr[-3000:]}"
        return self


class Server:
    """The client of ``forkserver.py`` (one per session)."""

    def __init__(self) -> None:
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
               "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}
        self.proc = subprocess.Popen([sys.executable, str(HERE / "forkserver.py")], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env)
        assert json.loads(self.proc.stdout.readline()) == {"ready": True}
        self.n = 0

    def _ask(self, req: dict) -> dict:
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def start(self, argv: list[str], cwd: Path, env: dict | None = None, cli: str = "eqhand") -> tuple[str, int]:
        self.n += 1
        ident = f"c{self.n}"
        answer = self._ask({"op": "start", "id": ident, "cli": cli, "argv": [str(a) for a in argv],
                            "cwd": str(cwd), "env": env or {}})
        return ident, answer["pid"]

    def wait(self, ident: str, argv: list[str]) -> Result:
        a = self._ask({"op": "wait", "id": ident})
        return Result([str(x) for x in argv], a["rc"], a["stdout"], a["stderr"], a["seconds"])

    def run(self, argv: list[str], cwd: Path, env: dict | None = None, cli: str = "eqhand") -> Result:
        return self.wait(self.start(argv, cwd, env, cli)[0], argv)

    def run_killed(self, argv: list[str], cwd: Path, after_s: float, cli: str = "eqhand") -> Result:
        """Start ``argv`` and ``kill -9`` it ``after_s`` seconds later (if it still runs)."""
        ident, pid = self.start(argv, cwd, cli=cli)
        time.sleep(after_s)
        os.kill(pid, signal.SIGKILL)  # a finished child is a zombie until waited for: the kill is harmless
        return self.wait(ident, argv)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)
        self.proc.stdout.close()


_TABLE: list[dict] = []


@pytest.fixture
def record(request):
    """``record(rc, message, checked)``: one row of the fault table (written to ``EQHAND_FAULTS_TABLE``,
    a Markdown file, at the end of the session when that variable names one)."""
    def add(rc: int, message: str, checked: str) -> None:
        _TABLE.append({"case": request.node.name.removeprefix("test_"), "rc": rc, "message": message,
                       "checked": checked})
    return add


def pytest_sessionfinish(session, exitstatus):
    target = os.environ.get("EQHAND_FAULTS_TABLE")
    if not target or not _TABLE:
        return
    rows = ["| case | exit | message (first line of stderr) | what was checked |", "|---|---|---|---|"]
    for r in _TABLE:
        msg = r["message"].replace("|", "\\|")
        rows.append(f"| {r['case']} | {r['rc']} | {msg} | {r['checked']} |")
    Path(target).write_text("\n".join(rows) + "\n", encoding="utf-8")


@pytest.fixture(scope="session")
def server():
    s = Server()
    yield s
    s.close()


def snapshot(folder: Path, skip: tuple[str, ...] = ()) -> dict[str, str]:
    """``{relative path: SHA-256}`` of every file under ``folder`` (names in ``skip`` left out)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name not in skip:
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def temporaries(folder: Path) -> list[str]:
    """Temporary files of interrupted atomic writes (``.NAME.*.tmp``) under ``folder``."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*.tmp"))


def weights(path: Path) -> dict:
    """The model and optimiser tensors of a checkpoint, flattened (for exact comparison)."""
    import torch

    from eqhand.checksum import leaves

    ck = torch.load(path, weights_only=True)
    return {k: v for k, v in leaves({"model": ck["model"], "optimizer": ck["optimizer"]})}


def same_weights(a: Path, b: Path) -> bool:
    import torch

    wa, wb = weights(a), weights(b)
    return wa.keys() == wb.keys() and all(
        torch.equal(wa[k], wb[k]) if isinstance(wa[k], torch.Tensor) else wa[k] == wb[k] for k in wa)


def log_records(run: Path) -> list[dict]:
    """``log.jsonl`` without the per-epoch wall times (``eqhand.train.TIME_KEYS``: the epoch's and
    its parts')."""
    from eqhand.train import TIME_KEYS

    recs = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines() if line.strip()]
    for r in recs:
        for key in TIME_KEYS:
            r.pop(key, None)
    return recs


@dataclasses.dataclass
class World:
    """The reference outputs of every writing command, made once through the fork server."""

    root: Path
    timings: dict[str, float]

    @property
    def ds(self) -> Path:
        return self.root / "ds"

    @property
    def run(self) -> Path:
        return self.root / "run"

    def reference(self, kind: str) -> Path:
        """The folder of ``kind``'s reference output."""
        return self.root / {"synth": "ds", "train": "run"}.get(kind, kind)

    @staticmethod
    def cli(kind: str) -> str:
        return "eqcheck" if kind == "report" else "eqhand"

    def argv(self, kind: str, out: Path) -> list[str]:
        """The command line of writing command ``kind`` with its output at ``out``."""
        r = self.root
        return {
            "synth": ["data", "synth", "--out", out, *SYNTH_OPTS],
            "train": ["train", "--model", "mlp", "--data", r / "ds", "--out", out, "--resume", *TRAIN_OPTS],
            # no overlay: rasterising an untrained model's mesh takes minutes (docs: the fault suite's notes)
            "predict": ["predict", r / "img" / "a.png", r / "img" / "b.png", "-o", out, "--checkpoint",
                        r / "run" / "best.pt", "--no-overlay"],
            "eval": ["eval", r / "run" / "best.pt", "--data", r / "ds", "--json", out / "eval.json"],
            "compare": ["compare", "--preset", "cpu", "--data", r / "ds", "--runs", r / "runs", "--out", out,
                        "--models", "mlp", "--no-train", "--no-progress", *TRAIN_OPTS[:-3], "--set",
                        f"model_overrides={TINY_MODEL}"],
            "grid": ["data", "grid", "--data", r / "ds" / "val", "--out", out / "grid.png", "--n", "4", "--tile", "32"],
            "report": ["report", "--results", r / "results.json", "--out", out],
        }[kind]


def comparable(kind: str, folder: Path) -> dict:
    """What must be equal between a reference output and a repeated one (timestamps left out)."""
    if kind == "train":
        return {"log": log_records(folder), "files": sorted(p.name for p in folder.iterdir())}
    if kind == "compare":
        doc = json.loads((folder / "tables-cpu.json").read_text())
        doc["meta"].pop("created", None)
        for r in doc["runs"].values():
            r.pop("wall_seconds_this_call", None)
        csvs = {p.name: p.read_text() for p in folder.glob("*.csv")}
        return {"json": doc, "csv": csvs}
    return snapshot(folder, skip=(".eqhand-lock",))


def _write_images(img: Path, ds: Path) -> None:
    import numpy as np
    from PIL import Image

    img.mkdir()
    for name, stem in (("a.png", "00000"), ("b.png", "00002")):
        Image.open(ds / "train" / f"{stem}.png").convert("RGB").resize((64, 64)).save(img / name)
    ramp = np.linspace(0.0, 1.0, 64 * 64, dtype=np.float32).reshape(64, 64)
    inf = ramp.copy()
    inf[10, 20] = np.inf
    nan = ramp.copy()
    nan[:4, :4] = np.nan
    Image.fromarray(inf, mode="F").save(img / "inf.tif")
    Image.fromarray(nan, mode="F").save(img / "nan.tif")
    Image.new("RGB", (64, 64), (40, 40, 40)).save(img / "flat.png")


def _write_results(path: Path) -> None:
    from eqcheck.results.recorder import write_results

    sample = HERE.parent / "eqcheck" / "report" / "fixtures" / "results_sample.json"
    write_results(path, json.loads(sample.read_text(encoding="utf-8")))


@pytest.fixture(scope="session")
def world(server, tmp_path_factory) -> World:
    """Dataset, a trained run, predictions, an evaluation, compare's tables, a grid and a report."""
    root = tmp_path_factory.mktemp("world")
    w = World(root, {})
    for kind, out in (("synth", root / "ds"), ("train", root / "run")):
        w.timings[kind] = server.run(w.argv(kind, out), root).ok().seconds
    _write_images(root / "img", root / "ds")
    _write_results(root / "results.json")
    shutil.copytree(root / "run", root / "runs" / "cpu" / "mlp")  # compare's finished run: the same settings
    (root / "eval").mkdir()
    for kind in ("predict", "eval", "compare", "grid"):
        out = root / kind
        w.timings[kind] = server.run(w.argv(kind, out), root, cli=w.cli(kind)).ok().seconds
    return w


def reference_report(server, world: World) -> None:
    """``eqcheck report``'s reference output (tens of seconds: made only where a case needs it)."""
    if "report" not in world.timings:
        world.timings["report"] = server.run(world.argv("report", world.root / "report"), world.root,
                                             cli="eqcheck").ok().seconds


@pytest.fixture
def tiny_disk(mount_tmpfs):
    """A 2 MB tmpfs at ``tmp_path / "tiny"`` (skipped with the reason where mounting is not allowed)."""
    return mount_tmpfs("2m")
