"""The eqhand command line: help for every subcommand, train/eval/compare/predict plumbing, clear errors.

The model registry, the template and the on-disk loader are replaced by the stand-ins of
training_standins (fast); the code paths from argv to files are the real ones.
"""

import json
import os

import pytest
import torch
from PIL import Image

import eqhand.evaluate as evaluate_mod
import eqhand.blueprint as blueprint_mod
import eqhand.train_inputs as train_inputs_mod
from eqhand.apps.cli import build_parser, main
from eqhand.apps.compare import compare, count_parameters
from eqhand.blueprint import Blueprint
from training_standins import BarData, PlainNet, SymmetrisedNet, mesh
from eqhand.evaluate import Rotated90

SUBCOMMANDS = ("train", "eval", "compare", "predict")


@pytest.fixture
def standins(monkeypatch, tmp_path):
    """emlp -> SymmetrisedNet, mlp/gnn -> PlainNet; the data directory holds train/val from BarData."""

    def build(cfg):
        kind = SymmetrisedNet if cfg["name"] == "emlp" else PlainNet
        return kind(width=4)

    def open_split(data_dir, split, cache=True, size=None):
        base = {"train": BarData(8, seed=0), "val": BarData(4, seed=1)}
        if split in base:
            return base[split]
        if split in ("val_rot90", "val_rot180", "val_rot270"):
            return Rotated90(base["val"], {"val_rot90": 1, "val_rot180": 2, "val_rot270": 3}[split])
        raise FileNotFoundError(f"split {split!r} not found under {data_dir}")

    standin = Blueprint(build=build, mesh=mesh())
    monkeypatch.setattr(blueprint_mod, "default_blueprint", lambda: standin)  # train, eval, compare and predict
    monkeypatch.setattr(train_inputs_mod, "open_split", open_split)
    monkeypatch.setattr(evaluate_mod, "open_split", open_split)
    data = tmp_path / "data"
    for s in ("train", "val"):
        (data / s).mkdir(parents=True)
    return data


TINY = ["--epochs", "1", "--image-size", "16", "--batch-size", "4", "--lr", "0.01", "--no-progress"]


def test_every_subcommand_has_help(capsys):
    parser = build_parser()
    for cmd in SUBCOMMANDS:
        with pytest.raises(SystemExit) as e:
            parser.parse_args([cmd, "--help"])
        assert e.value.code == 0
        text = capsys.readouterr().out
        assert f"usage: eqhand {cmd}" in text
        for line in text.splitlines():
            if line.strip().startswith("--") and "  " in line.strip():
                assert len(line.split("  ", 1)[1].strip()) > 0  # every option has a description
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    top = capsys.readouterr().out
    for cmd in (*SUBCOMMANDS, "data", "params"):
        assert cmd in top


def test_train_then_eval(standins, tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["train", "--model", "emlp", "--preset", "cpu", "--data", str(standins), "--out", str(out), *TINY])
    assert rc == 0, capsys.readouterr().err
    assert (out / "latest.pt").is_file() and (out / "log.jsonl").is_file() and (out / "curves.png").is_file()
    ck = torch.load(out / "latest.pt", weights_only=True)
    assert ck["train_config"]["preset"] == "cpu" and ck["train_config"]["image_size"] == 16
    # again without --resume: refused with a hint
    rc = main(["train", "--model", "emlp", "--data", str(standins), "--out", str(out), *TINY])
    assert rc == 2 and "--resume" in capsys.readouterr().err
    # resume with more epochs continues
    assert main(["train", "--model", "emlp", "--data", str(standins), "--out", str(out), "--resume",
                 *TINY, "--epochs", "2"]) == 0  # the last --epochs wins
    assert len((out / "log.jsonl").read_text().splitlines()) == 2
    capsys.readouterr()
    js = tmp_path / "eval.json"
    assert main(["eval", str(out), "--data", str(standins), "--json", str(js)]) == 0
    text = capsys.readouterr().out
    assert "val_rot90" in text and "ratio" in text
    res = json.loads(js.read_text())
    assert res["summary"]["ratio"] == pytest.approx(1.0, abs=1e-3)  # the symmetrised stand-in


def test_authors_code_and_set_options(standins, tmp_path):
    out = tmp_path / "run"
    assert main(["train", "--model", "mlp", "--data", str(standins), "--out", str(out), "--authors-code",
                 "--set", "lr_gamma=0.25", "--max-steps", "1", *TINY[2:]]) == 0
    cfg = torch.load(out / "latest.pt", weights_only=True)["train_config"]
    assert (cfg["lr"], cfg["laplacian_from_epoch"], cfg["lr_gamma"]) == (0.01, 50, 0.25)  # --lr wins over --authors-code


def test_clear_errors(standins, tmp_path, capsys):
    assert main(["eval", str(tmp_path / "missing.pt"), "--data", str(standins)]) == 2
    assert "checkpoint not found" in capsys.readouterr().err
    assert main(["train", "--model", "emlp", "--data", str(standins), "--set", "nonsense", *TINY]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err
    assert main(["train", "--model", "emlp", "--data", str(standins), "--out", str(tmp_path / "r"),
                 "--set", "no_such_field=1", *TINY]) == 2
    assert "no training setting 'no_such_field'" in capsys.readouterr().err
    txt = tmp_path / "a.txt"
    txt.write_text("not an image")
    run = tmp_path / "run"
    main(["train", "--model", "emlp", "--data", str(standins), "--out", str(run), "--max-steps", "1", *TINY])
    capsys.readouterr()
    assert main(["predict", str(txt), "-o", str(tmp_path / "pred"), "--checkpoint", str(run)]) == 2
    assert "is not an image file" in capsys.readouterr().err


def test_predict_from_the_command_line(standins, tmp_path, capsys):
    run = tmp_path / "run"
    main(["train", "--model", "emlp", "--data", str(standins), "--out", str(run), "--max-steps", "1", *TINY])
    img = tmp_path / "grey.png"
    Image.frombytes("L", (40, 30), bytes(range(200)) * 6).save(img)  # not one value: predict refuses those
    capsys.readouterr()
    assert main(["predict", str(img), "-o", str(tmp_path / "pred"), "--checkpoint", str(run), "--formats", "obj"]) == 0
    out = capsys.readouterr().out
    assert "converted to RGB" in out and "centre-cropped" in out
    assert sorted(p.name for p in (tmp_path / "pred").iterdir()) == [".eqhand-predict.json", "grey.obj", "grey_overlay.png"]


def test_compare_writes_tables_in_three_formats(standins, tmp_path):
    res = compare("cpu", data=standins, out=tmp_path / "reports", runs_dir=tmp_path / "runs", models=["emlp", "mlp"],
                  overrides={"epochs": 2, "image_size": 16, "batch_size": 4, "lr": 0.01, "val_every": 1},
                  progress=False, splits=["val", "val_rot90", "val_rot180", "val_rot270"])
    t = res["tables"]
    assert set(t["table2"]) == {"EMLP", "MLP"}
    assert t["table2"]["EMLP"]["ratio"] == pytest.approx(1.0, abs=1e-3)
    assert t["table1"]["MLP"]["vertex_loss"] > 0 and t["table1"]["MLP"]["epochs"] == 2
    assert t["table3"]["EMLP"]["total"] == pytest.approx(sum(p.numel() for p in SymmetrisedNet(4).parameters()) / 1e6)
    names = sorted(p.name for p in (tmp_path / "reports").iterdir())
    assert names == ["table1-cpu.csv", "table2-cpu.csv", "table3-cpu.csv", "tables-cpu.json", "tables-cpu.md"]
    md = (tmp_path / "reports" / "tables-cpu.md").read_text()
    assert "143.10" in md and "| EMLP |" in md and "Table 3" in md
    csv2 = (tmp_path / "reports" / "table2-cpu.csv").read_text().splitlines()
    assert csv2[0].startswith("method,fixed_mm,rotated_mm") and "paper_fixed_mm" in csv2[0]
    js = json.loads((tmp_path / "reports" / "tables-cpu.json").read_text())
    assert js["paper"]["table2"]["EMLP"]["rotated_mm"] == 10.41
    assert len(res["curves"]["EMLP"]["epoch"]) == 2
    # a second call trains nothing: the finished runs and their evaluation are reused
    again = compare("cpu", data=standins, out=tmp_path / "reports", runs_dir=tmp_path / "runs", models=["emlp"],
                    overrides={"epochs": 2, "image_size": 16, "batch_size": 4, "lr": 0.01}, progress=False,
                    splits=["val", "val_rot90", "val_rot180", "val_rot270"], train_missing=False)
    assert again["runs"]["emlp"]["trained_now"] is False
    assert again["tables"]["table2"]["EMLP"] == t["table2"]["EMLP"]
    # a stored run with other settings is not silently reused
    with pytest.raises(ValueError, match=r"other settings \(lr: run 0.01, now 0.02\)"):
        compare("cpu", data=standins, out=tmp_path / "reports", runs_dir=tmp_path / "runs", models=["emlp"],
                overrides={"epochs": 2, "image_size": 16, "batch_size": 4, "lr": 0.02}, progress=False,
                splits=["val"], train_missing=False)


def test_count_parameters_by_component():
    class M(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.encoder = torch.nn.Linear(2, 3)       # 9
            self.vector_map = torch.nn.Linear(1, 1)    # 2 -> reshaper
            self.projection = torch.nn.Linear(2, 2)    # 6 -> reshaper
            self.decoder = torch.nn.Linear(3, 1)       # 4
            self.extra = torch.nn.Parameter(torch.zeros(5))

    c = count_parameters(M())
    assert c == {"encoder": 9, "reshaper": 8, "decoder": 4, "other": 5, "total": 26}


def test_count_parameters_reads_stages_exposed_as_properties():
    class Staged(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.stages = torch.nn.ModuleList([torch.nn.Linear(2, 2), torch.nn.Linear(2, 1)])

        @property
        def encoder(self):
            return self.stages[0]

        @property
        def decoder(self):
            return self.stages[1]

    assert count_parameters(Staged()) == {"encoder": 6, "reshaper": 0, "decoder": 3, "other": 0, "total": 9}


def test_demo_merges_its_results_into_the_report_json(tmp_path):
    from eqhand.apps.demo import _merge_results

    path = tmp_path / "results.json"
    fresh = _merge_results(path, {"tables": {}}, [{"name": "a", "test": "eqhand.apps.demo"}], [])
    assert fresh["schema"] == "eqcheck.results/1" and [c["name"] for c in fresh["checks"]] == ["a"]
    path.write_text(json.dumps({"schema": "eqcheck.results/1", "created": "x",
                                "checks": [{"name": "suite", "test": "properties/test_x.py::t"},
                                           {"name": "old demo", "test": "eqhand.apps.demo"}]}))
    merged = _merge_results(path, {"tables": {"table2": {}}}, [{"name": "new demo", "test": "eqhand.apps.demo"}], [])
    assert [c["name"] for c in merged["checks"]] == ["suite", "new demo"]  # the demo's own are replaced
    assert merged["training"] == {"tables": {"table2": {}}}


@pytest.mark.slow
def test_mini_demo_end_to_end(tmp_path):
    """The demo on 16 + 4 hands at 64 px, 1 epoch, EMLP and MLP: every file appears and the JSON validates."""
    from eqcheck.report import validate_results

    from eqhand.apps.demo import run_demo

    summary = run_demo(data_dir=tmp_path / "data", runs_dir=tmp_path / "runs", out=tmp_path / "reports",
                       models=["emlp", "mlp"], overrides={"epochs": 1}, n_train=16, n_val=4, data_size=64,
                       progress=False)
    out = tmp_path / "reports"
    for name in ("tables-cpu.md", "table1-cpu.csv", "table2-cpu.csv", "table3-cpu.csv", "tables-cpu.json",
                 "results.json", "demo.json", "index.html"):
        assert (out / name).is_file(), name
    results = json.loads((out / "results.json").read_text())
    validate_results(results)
    statuses = {c["name"]: c["status"] for c in results["checks"]}
    assert statuses["EMLP trained (cpu preset): image -> mesh, C4"] == "passed"
    assert statuses["MLP trained (cpu preset): image -> mesh, C4"] == "failed"
    assert summary["tables"]["table2"]["EMLP"]["ratio"] == pytest.approx(1.0, abs=1e-3)
    assert len(results["meshes"]) == 2


def test_params_is_forwarded_with_its_options(monkeypatch, capsys):
    import eqhand.apps.parameters as params

    seen = {}
    monkeypatch.setattr(params, "main", lambda argv: seen.setdefault("argv", argv) and 0)
    assert main(["params", "--models", "mlp", "--presets", "small"]) == 0
    assert seen["argv"] == ["--models", "mlp", "--presets", "small"]


def test_eval_names_the_file_and_epoch_it_evaluates(standins, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--model", "emlp", "--data", str(standins), "--out", str(run), *TINY, "--epochs", "2"]) == 0
    capsys.readouterr()
    assert main(["eval", str(run), "--data", str(standins), "--splits", "val"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith(f"evaluating {run / 'best.pt'}: emlp, epoch ")
    assert "best so far: this epoch, val_mpvpe" in first


def test_the_py3nj_warning_is_silenced_and_only_it():
    """escnn's import warns that py3nj is missing (harmless for eqhand: reason in cli._quiet_known_warnings).
    The negative control imports escnn without the filter and sees the warning."""
    import subprocess
    import sys

    code = ("import warnings, sys\n"
            "if sys.argv[1] == 'quiet':\n    from eqhand.apps.cli import _quiet_known_warnings; _quiet_known_warnings()\n"
            "import escnn\nwarnings.warn('another warning stays')\n")
    procs = {k: subprocess.Popen([sys.executable, "-c", code, k], stderr=subprocess.PIPE, text=True)
             for k in ("quiet", "plain")}
    err = {k: p.communicate(timeout=300)[1] for k, p in procs.items()}
    if "py3nj" not in err["plain"]:
        pytest.skip("py3nj is installed here: escnn does not warn")
    assert "py3nj" not in err["quiet"] and "another warning stays" in err["quiet"]


def test_applications_let_idle_openmp_threads_sleep_unless_told_otherwise():
    """``eqhand.apps`` sets OMP_WAIT_POLICY=PASSIVE before torch loads OpenMP; a user's value wins."""
    import subprocess
    import sys

    code = "import os, eqhand.apps, sys; assert 'torch' not in sys.modules; print(os.environ['OMP_WAIT_POLICY'])"
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "PASSIVE"
    out = subprocess.run([sys.executable, "-c", code], env={**env, "OMP_WAIT_POLICY": "ACTIVE"},
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "ACTIVE"
