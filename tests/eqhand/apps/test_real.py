"""``eqhand real`` (``make real``) end to end on a tiny fixture in Ge et al.'s public layout: every part
runs and is timed, the report is written, the EMLP's rotated error equals its fixed error (exact
quarter turns) where the MLP's does not, and an interrupted protocol resumes without redoing
finished parts."""

import json

import pytest

from eqhand.apps import real as real_app
from eqhand.apps.real import run_real
from eqhand.errors import UsageError
from .real_fixture import tiny_settings


@pytest.fixture(scope="module")
def protocol(tmp_path_factory):
    root = tmp_path_factory.mktemp("real_protocol")
    s = tiny_settings(root)
    return s, run_real(s)


def test_every_part_ran_and_is_timed(protocol, capsys):
    s, res = protocol
    times = res["meta"]["times_s"]
    for part in ("synth", "handedness", "grids", "total",
                 *(f"{p} {m}" for m in ("emlp", "mlp", "gnn") for p in ("pretrain", "finetune", "evaluate"))):
        assert part in times and times[part] >= 0, part
    saved = json.loads((s.out / "results.json").read_text())
    assert saved["meta"]["times_s"] == times
    for name in ("table2.md", "table2.csv", "index.html", *(f"grid-{m}-{v}.png" for m in ("emlp", "mlp", "gnn")
                                                            for v in ("fixed", "rot90"))):
        assert (s.out / name).is_file(), name


def test_table2_in_joints_with_the_papers_numbers(protocol):
    s, res = protocol
    rows = {r["model"]: r for r in json.loads((s.out / "results.json").read_text())["table2"]}
    assert set(rows) == {"EMLP", "MLP", "GNN"}
    assert (rows["EMLP"]["paper_mesh_fixed"], rows["EMLP"]["paper_mesh_rotated"]) == (9.67, 10.41)
    emlp, mlp = rows["EMLP"], rows["MLP"]
    # quarter turns are exact on the re-centred crops: the EMLP's rotated error is its fixed error up to
    # float32 rounding (the issue measured 1e-5 mm on the real photos); the MLP has no such tie
    assert emlp["mpjpe_rotated"] == pytest.approx(emlp["mpjpe_fixed"], abs=1e-3)
    assert abs(mlp["mpjpe_rotated"] - mlp["mpjpe_fixed"]) > 1e-3
    for r in rows.values():
        assert r["mpjpe_fixed"] > 0 and 0 <= r["auc_fixed"] <= 1
        assert r["interpolation_share"] + r["model_share"] == pytest.approx(r["mpjpe_odd45"] - r["mpjpe_fixed"])
    table = (s.out / "table2.md").read_text()
    assert "| EMLP |" in table and "9.67" in table and "interpolation share" in table


def test_a_rerun_redoes_nothing_and_an_interrupted_run_resumes(protocol, tmp_path, monkeypatch):
    s, first = protocol
    stamps = {p: p.stat().st_mtime_ns for p in s.runs.rglob("*") if p.is_file()}
    again = run_real(s)
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # nothing retrained or re-evaluated
    assert again["runs"]["emlp"]["results"] == first["runs"]["emlp"]["results"]

    # interrupted while evaluating the second model (the baselines only: they build in a blink)
    t = tiny_settings(tmp_path, data=s.data, synth=s.synth, models=("mlp", "gnn"))
    calls = []
    real_eval = real_app.evaluate_run

    def interrupted(model, ck, settings):
        calls.append(model)
        if model == "gnn" and calls.count("gnn") == 1:
            raise KeyboardInterrupt
        return real_eval(model, ck, settings)

    monkeypatch.setattr(real_app, "evaluate_run", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_real(t)
    done = {p: p.stat().st_mtime_ns for p in t.runs.rglob("*") if p.is_file()}
    resumed = run_real(t)
    assert {p: p.stat().st_mtime_ns for p in done} == done  # the finished parts were kept as they were
    assert set(resumed["runs"]) == {"mlp", "gnn"} and calls == ["mlp", "gnn", "mlp", "gnn"]


def test_a_folder_that_is_no_target_is_refused(tmp_path):
    (tmp_path / "photos").mkdir()
    (tmp_path / "photos" / "a.jpg").write_bytes(b"")
    with pytest.raises(UsageError, match="params.mat"):
        run_real(tiny_settings(tmp_path, data=tmp_path / "photos"))
