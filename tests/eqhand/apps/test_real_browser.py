"""The real-photo protocol's page (``reports/real/index.html``) in headless Chromium: it loads with no
console error and no request, shows Table 2 and every picture grid (decoded, captioned), is not blank,
and a target path holding markup is shown as text. Negative control: the same checks fail on the page
with its grids' images broken and a script injected. Chromium missing: skipped locally, a failure in CI."""

from __future__ import annotations

import importlib.util
import io
import os
import sys
from pathlib import Path

import pytest
from PIL import Image, ImageStat

from eqhand.apps.real import run_real

from .real_fixture import tiny_settings

pytestmark = pytest.mark.browser

_PROBE = Path(__file__).resolve().parents[2] / "eqcheck" / "report" / "browser_probe.py"
_spec = importlib.util.spec_from_file_location("real_browser_probe", _PROBE)
probe = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = probe  # registered first: its dataclasses look their module up
_spec.loader.exec_module(probe)  # the report tests' probe: what a reader's browser sees of a page

MARKUP = '<img src=x onerror=alert(1)>'


@pytest.fixture(scope="module")
def browser():
    from eqcheck.report.screenshot import find_chromium, launch

    if find_chromium() is None:
        reason = "Chromium not found (expected `chromium` on PATH); install it with `bash scripts/ensure-chromium.sh`"
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI=true and {reason}", pytrace=False)
        pytest.skip(reason)
    with launch() as b:
        yield b


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """The page of the tiny protocol (the MLP alone: it trains in a blink), its target under a hostile name."""
    root = tmp_path_factory.mktemp("real_page") / MARKUP.replace("/", "_")
    s = tiny_settings(root, models=("mlp",))
    run_real(s)
    return s.out / "index.html"


def problems(report, figures: int) -> list[str]:
    out = [f"console: {e}" for e in report.console_errors] + [f"dialog: {d}" for d in report.dialogs]
    out += [f"request: {u}" for u in report.external_requests]
    if not report.dom.get("summary_visible"):
        out.append("no visible summary table")
    if report.dom.get("scripts") or report.dom.get("injected"):
        out.append("script or injected element in the page")
    if len(report.figures) != figures:
        out.append(f"expected {figures} figures, found {len(report.figures)}")
    for f in report.figures:
        if not (f["visible"] and f["img_decoded"] and f["img_scheme"] == "data"):
            out.append(f"figure {f['id']} not shown from a data: URI")
        if not f["caption"].startswith("Figure "):
            out.append(f"figure {f['id']} has no caption")
    img = Image.open(io.BytesIO(report.screenshot)).convert("L")
    if ImageStat.Stat(img).stddev[0] < 10:
        out.append("blank screenshot")
    return out


def test_the_real_report_page_in_chromium(browser, page):
    report = probe.inspect_page(page, browser, height=1200, full_page=True)
    assert problems(report, figures=2) == []  # the MLP's grids, fixed and turned by 90 degrees
    assert report.dom["summary_rows"] == 1
    assert MARKUP in report.text  # the hostile target path is text
    assert "Table 2 in joints" in report.text and "model's share" in report.text


def test_the_checks_catch_a_broken_page(browser, page, tmp_path):
    html = page.read_text(encoding="utf-8")
    broken = html.replace('src="data:image/jpeg;base64,', 'src="data:image/jpeg;base64,AAAA', 1)
    broken = broken.replace("</body>", "<script>console.error('boom')</script></body>")
    bad = tmp_path / "broken.html"
    bad.write_text(broken, encoding="utf-8")
    found = "\n".join(problems(probe.inspect_page(bad, browser), figures=3))
    for needle in ("expected 3 figures, found 2", "not shown from a data: URI", "script or injected"):
        assert needle in found, (needle, found)
