"""eqcheck.report.by_test and the page's Tests section: one row per test, hypothesis's examples
folded under it with the counterexample shown, labels and angles a person can read (issue 19)."""

from __future__ import annotations

import re

import pytest

from eqcheck.report import SCHEMA_ID
from eqcheck.report.by_test import fmt_angle, group_by_test, sane_angles, shown_status
from eqcheck.report.page import render_html

from .test_render import Page

TINY = "SO(3) (2.63e-154° about [0.000, 0.894, 0.447])"


def _check(test, status, phase=None, label="SO(3) (90° about x)", rel=1e-7, model="Net", stage="invariant", **kw):
    c = {"name": f"{model}: PointsRotation(SO(3)) -> Trivial(SO(3))", "test": test, "model": model, "stage": stage,
         "group": "SO(3)", "dtype": "float64", "status": status,
         "elements": [{"label": label, "radians": 1.0, "exact": True, "rel_max": rel, "abs_max": rel,
                       "passed": status == "passed", "status": status}],
         "worst": {"label": label, "rel_max": rel}, **kw}
    if phase:
        c["hypothesis"] = {"phase": phase}
    return c


BROKEN = "test_models.py::test_invariant[BrokenNet]"
GOOD = "test_models.py::test_invariant[Net]"


def _broken_run() -> list[dict]:
    """A broken model's hypothesis test: an explicit example passes, the search finds failures and
    shrinks them (some shrinking steps pass), then hypothesis replays the shrunk one."""
    checks = [_check(BROKEN, "passed", "final", model="BrokenNet")]
    for i, st in enumerate(["passed", "failed", "failed", "passed", "failed", "failed"]):
        checks.append(_check(BROKEN, st, "search", label=TINY if i == 3 else f"SO(3) ({10 + i}° about y)",
                             rel=0.3 if st == "failed" else 1e-16, model="BrokenNet"))
    last = _check(BROKEN, "failed", "final", label="SO(3) (90° about x)", rel=0.031, model="BrokenNet")
    last["hypothesis"]["falsifying"] = "test_invariant(model=BrokenNet(), g=..., x=build(None, 2, 0))"
    return checks + [last]


def test_a_broken_models_hypothesis_test_is_one_failed_row_with_its_counterexample():
    checks = _broken_run()
    (unit,) = group_by_test(checks)
    assert unit["status"] == "failed" and unit["hypothesis"] and unit["title"] == BROKEN
    assert unit["counterexample"] is checks[-1] and unit["shown"] == [checks[-1]]
    assert unit["falsifying"].startswith("test_invariant(model=BrokenNet()")
    assert len(unit["folded"]) == len(checks) - 1
    assert unit["phases"] == {"final": 2, "search": 6}
    assert unit["folded_counts"] == [("passed", 3), ("failed", 4)]


def test_a_passing_hypothesis_test_shows_its_worst_example():
    checks = [_check(GOOD, "passed", "search", rel=r) for r in (1e-16, 3e-15, 2e-16)]
    (unit,) = group_by_test(checks)
    assert unit["status"] == "passed" and unit["counterexample"] is None
    assert unit["shown"] == [checks[1]] and unit["worst"]["rel_max"] == 3e-15


def test_plain_tests_show_every_check_and_split_by_model():
    checks = [_check("t.py::test_e2e", "passed", model="EMLP"), _check("t.py::test_e2e", "untested", model="EMLP"),
              _check("t.py::test_e2e", "failed", model="MLP", expected="failed"), _check(None, "passed", model="X")]
    units = group_by_test(checks)
    assert [(u["model"], u["status"], len(u["shown"]), len(u["folded"])) for u in units] == [
        ("EMLP", "untested", 2, 0), ("MLP", "as expected", 1, 0), ("X", "passed", 1, 0)]
    assert units[2]["title"] == checks[3]["name"]  # no test id: the check's own name


def test_the_status_never_hides_a_failure_behind_an_expectation():
    assert shown_status({"status": "failed", "expected": "passed"}) == "failed"
    (unit,) = group_by_test([_check("t.py::t", "passed"), _check("t.py::t", "failed", expected="passed")])
    assert unit["status"] == "failed"


@pytest.mark.parametrize("degrees, text", [
    (0.0, "0°"), (90.0, "90°"), (-45.0, "−45°"), (126.113, "126.11°"), (0.0573, "0.0573°"), (1e-5, "1e-05°"),
    (1.5e-152, "<1e-6°"), (None, "—"), (float("nan"), "—"),
])
def test_fmt_angle(degrees, text):
    assert fmt_angle(degrees) == text


def test_sane_angles_rewrites_only_e_notation_degrees():
    assert sane_angles(TINY) == "SO(3) (<1e-6° about [0.000, 0.894, 0.447])"
    for label in ("C8[2] (90°)", "SO(3) (126.113° about [-0.598, -0.127, -0.792])", "SO(2) (1e-05°)"):
        assert sane_angles(label) == label
    assert sane_angles(None) is None


def _page(checks, **more) -> str:
    return render_html({"schema": SCHEMA_ID, "checks": checks, **more})


def test_the_page_reads_like_the_test_run():
    checks = _broken_run() + [_check(GOOD, "passed", "search") for _ in range(8)]
    html = _page(checks)
    assert html.count('<details class="test"') == 2  # two tests, not 16 checks
    header = html.split('<header class="top">', 1)[1].split("</header>", 1)[0]
    assert "2 tests · 16 checks" in header
    assert re.search(r'<span class="pill failed">1 failed</span>', header)
    assert re.search(r'<span class="pill passed">1 passed</span>', header)
    tests = html.split('<section id="tests">', 1)[1]
    broken = tests.split('<details class="test"', 2)[1]
    assert " open>" in broken.split("\n", 1)[0] and "Counterexample" in broken
    assert "test_invariant(model=BrokenNet(), g=..., x=build(None, 2, 0))" in broken
    assert "7 other examples (3 passed, 4 failed): tried while searching and shrinking; explicit examples included" \
        in broken
    assert 'class="examples"' in broken and "2.63e-154" not in html and "&lt;1e-6°" in html
    good = tests.split('<details class="test"', 2)[2]
    assert " open>" not in good.split("\n", 1)[0] and "Worst example" in good
    rows = [r for r in Page(html).summary if r]
    assert [(r[0][1], r[1][1], r[2]) for r in rows] == [("BrokenNet", "invariant", ("cell failed", "1 failed")),
                                                         ("Net", "invariant", ("cell passed", "1 passed"))]


def test_labels_named_after_the_test_are_said_so():
    html = _page([_check(GOOD, "passed", labels_from_test=["model", "stage"])])
    assert "model and stage named after the test (the check gave none)." in html


def test_a_users_report_leaves_out_the_sections_it_has_no_data_for():
    html = _page([_check(GOOD, "passed")])
    for section in ("curves", "blame", "lie", "meshes", "training", "mutants", "performance", "precision"):
        assert f'<section id="{section}">' not in html, section
    line = re.search(r'<p class="absent" id="hidden-sections">(.*?)</p>', html, re.S).group(1)
    keys = re.findall(r'data-absent="([^"]+)"', line)
    assert keys == ["curves", "traces", "lie", "meshes", "training", "mutants", "bench", "precision"]
    assert html.index('<section id="summary">') < html.index('<section id="tests">')


def test_an_eqhand_report_still_says_what_it_lacks():
    """With some of eqhand's own data (here training tables) every section is shown, the empty
    ones as Absent (the negative control of the test above)."""
    html = _page([_check(GOOD, "passed")], training={"tables": {"table3": {"EMLP": {"total": 1.0}}}})
    assert 'id="hidden-sections"' not in html
    for key in ("curves", "traces", "lie", "meshes", "mutants", "bench", "precision"):
        assert f'data-absent="{key}"' in html, key
