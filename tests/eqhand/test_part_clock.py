"""eqhand.part_clock: per-part sums of wall and CPU seconds."""

from __future__ import annotations

import time

import pytest

from eqhand.part_clock import PartClock


def test_parts_sum_their_spans_and_count_them():
    clock = PartClock()
    t0 = time.perf_counter()
    for _ in range(3):
        with clock.part("a"):
            time.sleep(0.01)
    with clock.part("b"):
        sum(range(20000))
    total = time.perf_counter() - t0
    d = clock.as_dict()
    assert list(d) == ["a", "b"] and d["a"]["count"] == 3 and d["b"]["count"] == 1
    assert d["a"]["wall_s"] >= 0.03  # three sleeps of 10 ms
    assert d["a"]["wall_s"] + d["b"]["wall_s"] <= total + 1e-3  # parts that do not nest fit in their span
    assert clock.wall("never") == 0.0  # exact by construction: a part never timed adds nothing


def test_a_block_that_raises_is_still_counted_and_negative_spans_are_refused():
    clock = PartClock()
    with pytest.raises(KeyError), clock.part("x"):
        raise KeyError("boom")
    assert clock.as_dict()["x"]["count"] == 1
    with pytest.raises(ValueError, match="non-negative"):
        clock.add("y", -1.0)
