"""The benchmark record itself: interleaved timing, the atomic writer, the JSON and its summary."""

from __future__ import annotations

import json
import math

import pytest
from bench_record import SCHEMA, BenchRecord, side_by_side, to_markdown, write_atomic


def test_side_by_side_gives_every_side_the_same_rounds_interleaved():
    calls = []
    t = side_by_side({"a": lambda: calls.append("a"), "b": lambda: calls.append("b")}, rounds=3, warmup=2)
    assert calls == ["a", "b"] * 5
    assert len(t["a"].wall) == len(t["b"].cpu) == 3
    assert t["a"].min_s <= t["a"].median_s
    with pytest.raises(ValueError, match="rounds"):
        side_by_side({"a": lambda: None}, rounds=0, warmup=0)


def test_record_round_trips_to_json_without_nan_and_states_targets(tmp_path):
    rec = BenchRecord(threads=1)
    rec.add("predict", "x", {"per_image_s": math.nan})
    assert rec.target("a", 2.0, 3.0) is False and rec.target("b", 0.5, 1.0, higher_is_better=False) is True
    data = rec.to_json()
    assert data["schema"] == SCHEMA and data["complete"] is False
    assert data["predict"]["x"]["per_image_s"] is None
    path = write_atomic(tmp_path / "sub" / "bench.json", json.dumps(data))
    assert json.loads(path.read_text())["targets"][0] == {"name": "a", "value": 2.0, "target": 3.0, "unit": "x",
                                                          "higher_is_better": True, "met": False}
    assert not [p for p in path.parent.iterdir() if p.name.endswith(".tmp")]
    text = to_markdown(data)
    assert "| a | 2 x | >= 3 x | NO |" in text and "| b | 0.5 x | <= 1 x | yes |" in text
    with pytest.raises(TypeError, match="dict"):
        rec.add("predict", "y", [1, 2])
