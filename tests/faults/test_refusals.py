"""Refusals that must be clean (issue 21): non-finite or one-valued images, the contract breaks of
point 6 (compare with a run of other settings; a terminal that cannot show '°'), and no folder or
record left behind by a refused command (point 8).
"""

from __future__ import annotations

import json
import shutil

import pytest

from conftest import TINY_MODEL, TRAIN_OPTS, snapshot

IMAGES = [("inf.tif", r"inf.tif has 1 non-finite pixel(s) of 4096 (1 +inf); expected finite pixel values"),
          ("nan.tif", r"nan.tif has 16 non-finite pixel(s) of 4096 (16 NaN); expected finite pixel values"),
          ("flat.png", r"flat.png is degenerate: all 4096 pixel(s) have the same value (40, 40, 40)")]


@pytest.mark.parametrize("name, expected", IMAGES, ids=[n for n, _ in IMAGES])
def test_bad_pixels_are_refused_leaving_nothing_unless_allowed(server, world, tmp_path, record, name, expected):
    out = tmp_path / "pred"
    argv = ["predict", world.root / "img" / name, "-o", out, "--checkpoint", world.run / "best.pt", "--no-overlay"]
    refused = server.run(argv, world.root)
    line = refused.one_error_line()
    assert refused.rc == 2 and line.startswith(f"eqhand: error: {world.root / 'img' / expected}"), line
    assert "--allow-nonfinite" in line and not out.exists()  # no folder, no .eqhand-predict.json
    allowed = server.run([*argv, "--allow-nonfinite"], world.root).ok()
    notice = "replaced" if name.endswith(".tif") else "predicted anyway (--allow-nonfinite)"
    assert any(notice in s for s in allowed.stdout.splitlines()), allowed.stdout
    assert (out / f"{name.split('.')[0]}.ply").is_file()
    record(refused.rc, line, "no output folder left; with --allow-nonfinite: exit 0, a notice, the meshes written")


def test_compare_with_a_run_of_other_settings_is_a_user_error(server, world, tmp_path, record):
    runs = tmp_path / "runs"
    shutil.copytree(world.root / "runs", runs)
    before = snapshot(runs)
    argv = ["compare", "--preset", "cpu", "--data", world.ds, "--runs", runs, "--out", tmp_path / "tables", "--models",
            "mlp", "--no-train", "--no-progress", *TRAIN_OPTS[:-3], "--lr", "0.002", "--set",
            f"model_overrides={TINY_MODEL}"]
    refused = server.run(argv, world.root)
    line = refused.one_error_line()
    assert refused.rc == 2 and line.startswith(f"eqhand: error: {runs / 'cpu' / 'mlp'} holds a mlp run with other "
                                               "settings (lr: run 0.001, now 0.002)"), line
    assert snapshot(runs) == before and not (tmp_path / "tables").exists()
    record(refused.rc, line, "the stored run unchanged; no tables folder left")


def test_an_ascii_terminal_gets_the_json_first_and_ascii_text(server, world, tmp_path, record):
    out = tmp_path / "e.json"
    argv = ["eval", world.run / "best.pt", "--data", world.ds, "--json", out]
    result = server.run(argv, world.root, env={"PYTHONIOENCODING": "ascii"}).ok()
    assert json.loads(out.read_text())["results"] == json.loads((world.root / "eval" / "eval.json").read_text())["results"]
    assert " deg:" in result.stdout and "°" not in result.stdout  # "45°: 12.3" printed as "45 deg: 12.3"
    record(result.rc, "(no error)", "PYTHONIOENCODING=ascii: --json written (equal to the UTF-8 run's), '°' shown as "
                                    "' deg'")


def test_a_refused_init_or_predict_leaves_no_folder_and_no_record(server, world, tmp_path, record):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    train = server.run(["train", "--model", "mlp", "--data", world.ds, "--out", tmp_path / "a" / "run", "--init", bad,
                        *TRAIN_OPTS], world.root)
    line = train.one_error_line()
    assert train.rc == 2 and "bad.pt" in line and not (tmp_path / "a").exists(), line
    empty = tmp_path / "empty"
    empty.mkdir()
    predict = server.run(["predict", world.root / "img" / "a.png", "-o", empty, "--checkpoint", bad], world.root)
    assert predict.rc == 2 and list(empty.iterdir()) == [], predict.stderr  # no .eqhand-predict.json left
    record(train.rc, line, "train --init: no run folder (nor its parent) left; predict into an empty folder: still "
                           "empty")
