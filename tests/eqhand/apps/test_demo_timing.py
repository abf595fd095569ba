"""eqhand.apps.demo_timing: a lane's wall time = its models' parts + evaluation + the rest."""

from __future__ import annotations

import pytest

from eqhand.apps.demo_timing import PARTS, format_breakdown, lane_breakdown


def timing(step, other=1.0):
    return {"parts": {p: {"wall_s": step if p == "step" else other, "cpu_s": 0.5} for p in PARTS}}


def test_lane_rows_add_their_models_and_name_the_share_outside_steps():
    runs = {"mlp": {"train_timing": timing(50.0), "eval_seconds": 3.0},
            "gnn": {"train_timing": timing(60.0), "eval_seconds": 4.0},
            "emlp": {"train_timing": timing(200.0), "eval_seconds": 10.0}}
    rows = lane_breakdown([["emlp"], ["gnn", "mlp"]], {"emlp": 230.0, "gnn+mlp": 130.0}, runs)
    emlp, base = rows
    assert emlp["steps_s"] == pytest.approx(200.0) and emlp["eval_s"] == pytest.approx(10.0)
    assert emlp["other_s"] == pytest.approx(230.0 - 200.0 - 5 * 1.0 - 10.0)  # wall = parts + eval + other
    assert emlp["overhead"] == pytest.approx(0.15)
    assert base["steps_s"] == pytest.approx(110.0) and base["parts_cpu_s"]["step"] == pytest.approx(1.0) and base["timed"]
    text = format_breakdown(rows)
    assert "| emlp | 230.0 |" in text and "15.0 %" in text


def test_a_model_trained_before_the_demo_is_marked_untimed():
    rows = lane_breakdown([["emlp"]], {}, {"emlp": {"train_timing": None}})
    assert rows[0]["timed"] is False and rows[0]["overhead"] is None and rows[0]["wall_s"] is None
    assert "| emlp | - |" in format_breakdown(rows)
