import argparse
import json

from eqhand.data import commands


def test_synth_check_grid_via_main(tmp_path, capsys):
    out = tmp_path / "synth"
    rc = commands.main(["synth", "--out", str(out), "--n-train", "2", "--n-val", "1", "--size", "16",
                        "--train-rotation", "10", "--workers", "1", "--no-progress"])
    assert rc == 0 and "2 train + 1 val hands" in capsys.readouterr().out
    meta = json.loads((out / "dataset.json").read_text())
    assert meta["config"]["rotation_range_deg"] == 10.0 and meta["config"]["size"] == 16
    assert commands.main(["check", "--data", str(out)]) == 0
    assert commands.main(["grid", "--data", str(out / "val_rot45"), "--out", str(tmp_path / "g.png"), "--tile", "32"]) == 0
    assert (tmp_path / "g.png").stat().st_size > 100
    # a damaged file makes check fail
    (out / "train" / "00001.npz").write_bytes(b"broken")
    assert commands.main(["check", "--data", str(out)]) == 2
    # different settings on the same folder: a clear error, exit status 2
    rc = commands.main(["synth", "--out", str(out), "--n-train", "2", "--n-val", "1", "--size", "16",
                        "--workers", "1", "--no-progress"])
    assert rc == 2 and "--clean" in capsys.readouterr().err


def test_register_adds_data_subcommands():
    parser = argparse.ArgumentParser(prog="eqhand")
    sub = parser.add_subparsers(dest="command")
    commands.register(sub)
    args = parser.parse_args(["data", "synth", "--out", "x", "--n-train", "5"])
    assert args.n_train == 5 and args.n_val == 83 and args.size == 256 and args.train_rotation == 30.0
    assert callable(args.func)
    args = parser.parse_args(["data", "grid"])
    assert args.data == "data/synth/val" and args.out == "reports/sample_grid.png"


def test_real_world_check_and_grid(ge2019_dir, tmp_path, capsys):
    root, _ = ge2019_dir
    assert commands.main(["check", "--real-world", str(root)]) == 0
    assert "3 samples" in capsys.readouterr().out
    assert commands.main(["grid", "--data", str(root), "--recentre", "--out", str(tmp_path / "rw.png"), "--tile", "64"]) == 0
    assert commands.main(["check", "--real-world", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err
