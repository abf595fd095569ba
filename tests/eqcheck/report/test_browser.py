"""The report in a real browser: the system's headless Chromium, driven by Playwright.

Checks, on the page rendered from the sample results (and on reports/index.html when a previous
run left one): it loads with no console error, makes no network request, shows the summary table
and every figure (visible, image decoded, captioned), its screenshot is not blank, and a module
name containing HTML markup is text, not executed. Each check has a negative control on a broken
page, so that a check that cannot fail would be noticed.

Beside eqhand's report, a newcomer's: a small project of its own (fixtures/newcomer: plain-torch
models, each with a broken twin, tested with assert_equivariant and hypothesis) run by pytest in a
fresh folder, its page opened in Chromium: one row per test, the broken ones open on the
counterexample hypothesis reported with the other examples folded away, models named after the
tests' parameters, no section of eqhand's, and no angle in e-notation.

Chromium missing: skipped locally with the reason; a failure when CI=true (`make verify` installs
it through scripts/ensure-chromium.sh).
"""

from __future__ import annotations

import copy
import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image, ImageStat

from eqcheck.report import render
from eqcheck.report import page as page_module
from eqcheck.report.screenshot import find_chromium, launch

from .browser_probe import PageReport, inspect_page

from .conftest import FIXTURES, XSS, expected_figure_count

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def browser():
    if find_chromium() is None:
        reason = ("Chromium not found (expected `chromium` on PATH or /usr/bin/chromium); "
                  "install it with `bash scripts/ensure-chromium.sh`")
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI=true and {reason}: the browser test must run in CI", pytrace=False)
        pytest.skip(reason)
    with launch() as b:
        yield b


def blankness(png: bytes) -> tuple[float, float]:
    """(grey-level standard deviation, fraction of pixels that differ from the corner colour)."""
    img = Image.open(io.BytesIO(png)).convert("L")
    std = ImageStat.Stat(img).stddev[0]
    corner = img.getpixel((0, 0))
    hist = img.histogram()
    return std, 1.0 - hist[corner] / (img.width * img.height)


def page_problems(report: PageReport, expected_figures: int | None = None) -> list[str]:
    """Everything wrong with a loaded report page, as readable lines (empty when all is well)."""
    problems = [f"console: {e}" for e in report.console_errors]
    problems += [f"dialog opened (script ran): {d}" for d in report.dialogs]
    problems += [f"network request: {u}" for u in report.external_requests]
    dom = report.dom
    if not dom.get("summary_visible"):
        problems.append("the summary table (#summary-table) is missing or not visible")
    if dom.get("scripts"):
        problems.append(f"{dom['scripts']} <script> element(s) in the page")
    if dom.get("injected"):
        problems.append(f"{dom['injected']} element(s) injected from text (markup not escaped)")
    figures = report.figures
    if expected_figures is not None and len(figures) != expected_figures:
        problems.append(f"expected {expected_figures} figures, found {len(figures)}")
    for f in figures:
        if not (f["visible"] and f["img_visible"]):
            problems.append(f"figure {f['id']} is not visible")
        if not f["img_decoded"] or f["img_scheme"] != "data":
            problems.append(f"figure {f['id']}: image not decoded from a data: URI ({f['img_scheme']})")
        if not (f["caption_visible"] and f["caption"].startswith("Figure ")):
            problems.append(f"figure {f['id']} has no visible caption")
    std, inked = blankness(report.screenshot)
    if std < 10 or inked < 0.02:
        problems.append(f"the screenshot looks blank (grey std {std:.1f}, {inked:.1%} non-background)")
    return problems


def test_sample_report_in_chromium(browser, rendered_sample, sample_results, tmp_path):
    report = inspect_page(rendered_sample, browser, height=1000)
    assert page_problems(report, expected_figure_count(sample_results)) == []
    assert report.requests and report.requests[0] == report.url  # requests were recorded at all
    assert report.dom["summary_rows"] == len({(c["model"], c["stage"]) for c in sample_results["checks"]})
    assert XSS in report.text  # the hostile module name is shown, as text
    assert Image.open(io.BytesIO(report.screenshot)).size == (1280, 1000)


def test_generated_report_in_chromium(browser, request):
    """The report the main test session just left in reports/ (the plugin writes it at session end;
    `make verify` runs the browser tests in a second session, with EQCHECK_REPORT_REQUIRED=1)."""
    html = request.config.rootpath / "reports" / "index.html"
    if not html.is_file():
        reason = f"no {html} yet: the eqcheck plugin writes it at the end of a test session"
        if os.environ.get("EQCHECK_REPORT_REQUIRED") == "1":
            pytest.fail(reason)
        pytest.skip(reason)
    expected = None
    results = html.parent / "results.json"
    if results.is_file() and results.stat().st_mtime <= html.stat().st_mtime:
        expected = expected_figure_count(json.loads(results.read_text(encoding="utf-8")))
    report = inspect_page(html, browser)
    assert page_problems(report, expected) == []


@pytest.fixture(scope="module")
def newcomer(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """The newcomer's project run by pytest in a folder of its own: (its reports folder, the run)."""
    project = tmp_path_factory.mktemp("newcomer")
    shutil.copytree(FIXTURES / "newcomer", project, dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns("__pycache__", ".hypothesis", "reports"))
    env = {**os.environ, "EQCHECK_PROFILE": "fast"}
    run = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-o", "python_files=check_*.py",
                          "--eqcheck-report-dir", str(project / "reports"), str(project)],
                         cwd=project, capture_output=True, text=True, timeout=900, env=env)
    return project / "reports", run


def test_a_newcomers_report_reads_like_the_test_run(browser, newcomer):
    reports, run = newcomer
    assert run.returncode == 1 and "2 failed, 2 passed" in run.stdout, run.stdout[-3000:] + run.stderr[-3000:]
    results = json.loads((reports / "results.json").read_text(encoding="utf-8"))
    tests = {c["test"] for c in results["checks"]}
    assert len(tests) == 4 and len(results["checks"]) > 20  # hypothesis tried many examples
    report = inspect_page(reports / "index.html", browser, height=1400)
    assert page_problems(report, expected_figures=0) == []
    rows = report.dom["tests"]
    assert len(rows) == 4 and report.dom["summary_rows"] == 4  # one row per test, not per example
    broken = [r for r in rows if r["summary"].startswith("failed")]
    good = [r for r in rows if r["summary"].startswith("passed")]
    assert len(broken) == 2 and len(good) == 2, [r["summary"] for r in rows]
    for r in broken:  # open on the shrunk counterexample; the search and shrinking folded away
        assert r["open"] and r["counterexample_visible"] and r["falsifying_visible"], r
        assert r["element_rows_visible"] == 1 and r["folded_rows"] > 0 and r["folded_rows_visible"] == 0, r
    for r in good:
        assert not r["open"] and r["folded_rows_visible"] == 0, r
    summary = report.dom["summary_text"]
    for model, stage in (("Smooth", "blur commutes with quarter turns"), ("Skewed", "blur commutes with quarter turns"),
                         ("DistanceScore", "score is invariant"), ("ShiftedScore", "score is invariant")):
        assert re.search(rf"{model}\s+{stage}", summary), (model, summary)
    assert set(report.dom["sections"]) == {"summary", "tests", "environment"}, report.dom["sections"]
    assert "Not in these results, so not shown:" in report.text
    assert not re.search(r"\de-\d+°", report.text), re.findall(r".{30}\de-\d+°", report.text)


# -- negative controls: the same checks on broken pages ------------------------------------------


BROKEN = """<!DOCTYPE html><html><head><meta charset="utf-8"><title>broken</title></head><body>
<table id="summary-table" style="display:none"><tbody><tr><td>x</td></tr></tbody></table>
<figure id="f1" style="visibility:hidden"><img src="data:image/png;base64,iVBORw0KGgo="><figcaption></figcaption></figure>
<img src="http://127.0.0.1:9/pixel.png">
<script>console.error("boom"); alert("ran");</script>
</body></html>"""


def test_checks_catch_a_broken_page(browser, tmp_path):
    path = tmp_path / "broken.html"
    path.write_text(BROKEN, encoding="utf-8")
    problems = "\n".join(page_problems(inspect_page(path, browser), expected_figures=2))
    for needle in ("console: console.error: boom", "dialog opened", "network request: http://127.0.0.1:9/pixel.png",
                   "summary table", "<script>", "expected 2 figures, found 1", "figure f1 is not visible",
                   "figure f1: image not decoded", "figure f1 has no visible caption", "screenshot looks blank"):
        assert needle in problems, (needle, problems)


def test_checks_catch_unescaped_markup(browser, tmp_path, monkeypatch, sample_results):
    """The report's own template with autoescape off: the injected <img> is found and blocked."""
    real = page_module._environment_jinja

    def unsafe():
        env = real()
        env.autoescape = False
        return env

    monkeypatch.setattr(page_module, "_environment_jinja", unsafe)
    results = copy.deepcopy(sample_results)
    results.update(curves=[], traces=[], lie=[], meshes=[], training=None)  # a check name holds the markup
    report = inspect_page(render(results, tmp_path), browser)
    problems = "\n".join(page_problems(report))
    assert "injected from text" in problems, problems
    assert XSS not in report.text
    # the page's Content-Security-Policy blocked the injected image, and said so on the console
    assert any("Content Security Policy" in e for e in report.console_errors), report.console_errors
