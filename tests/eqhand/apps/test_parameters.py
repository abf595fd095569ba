"""The parameter table: rows per model, preset and component; totals add up; the paper preset is
close to Table 3 (baselines counted on the meta device); the command prints it."""

from __future__ import annotations

import json

import pytest

from eqhand.apps.parameters import PAPER_TABLE3, format_table, main, parameter_rows


def test_rows_add_up_and_baselines_match_table_3():
    rows = parameter_rows(["mlp", "gnn"], ["paper", "small"])
    assert len(rows) == 2 * 2 * 4
    for model in ("mlp", "gnn"):
        for preset in ("paper", "small"):
            part = [r for r in rows if r.model == model and r.preset == preset]
            total = part[-1]
            assert [r.component for r in part] == ["encoder", "reshaper", "decoder", "total"]
            assert total.stored == sum(r.stored for r in part[:3]) and all(r.free == r.stored for r in part)
        paper = [r for r in rows if r.model == model and r.preset == "paper"]
        for r, expected in zip(paper[:3], PAPER_TABLE3[model][:3]):
            assert r.paper_millions == expected and abs(r.comparable / 1e6 / expected - 1) < 0.01
    small = [r for r in rows if r.preset == "small" and r.component == "total"]
    assert all(r.paper_millions is None and r.stored < 5e6 for r in small)


def test_emlp_rows_count_stored_and_free(capsys):
    rows = parameter_rows(["emlp"], ["small"])
    enc, reshaper, dec, total = rows
    assert enc.stored == enc.free == enc.comparable > 0
    assert reshaper.comparable <= reshaper.free and dec.comparable <= dec.free  # linear part only
    assert total.comparable == enc.comparable + reshaper.comparable + dec.comparable
    assert "emlp   small   encoder" in format_table(rows)


@pytest.mark.slow
def test_emlp_paper_preset_is_close_to_table_3():
    enc, reshaper, dec, total = parameter_rows(["emlp"], ["paper"])
    for r, expected in zip((enc, reshaper, dec), PAPER_TABLE3["emlp"][:3]):
        assert abs(r.comparable / 1e6 / expected - 1) < 0.05, (r.component, r.comparable, expected)


def test_main_prints_table_and_json(capsys):
    assert main(["--models", "mlp", "--presets", "small"]) == 0
    out = capsys.readouterr().out
    assert "mlp    small   total" in out and "stored M" in out
    assert main(["--models", "gnn", "--presets", "paper", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[2]["component"] == "decoder" and rows[2]["paper_millions"] == 0.56
