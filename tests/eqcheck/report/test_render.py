"""eqcheck.report: schema validation, the rendered page's content, self-containment, escaping,
atomic writes and the command line. (The page in a real browser: test_browser.py.)"""

from __future__ import annotations

import base64
import copy
import io
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import jinja2
import pytest
import torch
from PIL import Image

import eqcheck.report
from eqcheck.cli import main
from eqcheck.errors import InvalidArgument
from eqcheck.report import SCHEMA_ID, ResultsNotFound, ResultsSchemaError, load_results, render
from eqcheck.report import page as page_module
from eqcheck.report.figures import blame_figure
from eqcheck.report.page import fmt_num, render_html

from .conftest import RANK, SAMPLE, XSS, expected_figure_count


class Page(HTMLParser):
    """The parts of a page the tests look at: tags with attributes, figures, summary cells."""

    def __init__(self, html: str):
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict]] = []
        self.figures: list[dict] = []
        self.summary: list[list[tuple[str, str]]] = []  # rows of (class, text)
        self._fig = self._caption = self._cell = None
        self._in_summary = False
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "figure":
            self._fig = {"id": a.get("id"), "imgs": [], "caption": ""}
        elif tag == "img" and self._fig is not None:
            self._fig["imgs"].append(a.get("src", ""))
        elif tag == "figcaption" and self._fig is not None:
            self._caption = []
        elif tag == "table" and a.get("id") == "summary-table":
            self._in_summary = True
        elif self._in_summary and tag == "tr":
            self.summary.append([])
        elif self._in_summary and tag == "td":
            self._cell = [a.get("class", ""), []]

    def handle_endtag(self, tag):
        if tag == "figcaption" and self._caption is not None:
            self._fig["caption"] = "".join(self._caption).strip()
            self._caption = None
        elif tag == "figure" and self._fig is not None:
            self.figures.append(self._fig)
            self._fig = None
        elif tag == "table" and self._in_summary:
            self._in_summary = False
        elif tag == "td" and self._cell is not None:
            self.summary[-1].append((self._cell[0], "".join(self._cell[1]).strip()))
            self._cell = None

    def handle_data(self, data):
        if self._caption is not None:
            self._caption.append(data)
        if self._cell is not None:
            self._cell[1].append(data)


def external_references(html: str) -> list[str]:
    """Every reference the page could fetch: src / href / srcset / CSS url() not data: or #anchor."""
    found = []
    page = Page(html)
    for tag, attrs in page.tags:
        if tag == "script":
            found.append(f"<script {attrs}>")
        for key in ("src", "href", "srcset", "poster", "action", "data"):
            value = attrs.get(key)
            if value is not None and not (value.startswith("data:") or value.startswith("#")):
                found.append(f"<{tag} {key}={value!r}>")
    for url in re.findall(r"url\(\s*['\"]?([^'\")]+)", html):
        if not url.startswith("data:"):
            found.append(f"css url({url})")
    found += [f"css {m}" for m in re.findall(r"@import[^;]*", html)]
    return found


def raw_markup(html: str) -> bool:
    """True when the hostile module name appears as live markup rather than as escaped text."""
    return any(tag == "img" and attrs.get("src") == "x" for tag, attrs in Page(html).tags)


# -- the page ------------------------------------------------------------------------------------


def test_public_api_is_exactly_all():
    public = {n for n in vars(eqcheck.report) if not n.startswith(("_", "@"))} - {
        "page", "schema", "figures", "paper", "screenshot", "annotations", "sections", "by_test"}
    assert set(eqcheck.report.__all__) == public


def test_page_is_one_self_contained_file(rendered_sample):
    html = rendered_sample.read_text(encoding="utf-8")
    assert external_references(html) == []
    assert [p.name for p in rendered_sample.parent.iterdir()] == ["index.html"]  # no temp leftovers
    csp = [a for t, a in Page(html).tags if t == "meta" and a.get("http-equiv") == "Content-Security-Policy"]
    assert csp and "default-src 'none'" in csp[0]["content"]


def test_external_reference_detector_catches_each_kind():
    """Negative control for the self-containment check."""
    for bad in ('<img src="http://example.org/a.png">', '<link rel="stylesheet" href="https://cdn/x.css">',
                "<script>1</script>", "<style>body{background:url(https://x/y.png)}</style>",
                "<style>@import 'x.css';</style>", '<img srcset="a.png 2x">'):
        assert external_references(f"<html><body>{bad}</body></html>"), bad
    assert external_references('<img src="data:image/png;base64,AAAA"><a href="#s">s</a>') == []


def test_markup_in_names_is_escaped(rendered_sample):
    html = rendered_sample.read_text(encoding="utf-8")
    assert "&lt;img src=x onerror=alert(1)&gt;" in html
    assert not raw_markup(html)
    assert "{{ 7*7 }}" in html and ">49<" not in html  # a template expression in a name stays text


def test_escaping_check_fails_without_autoescape(monkeypatch, sample_results):
    """Negative control: the same template with autoescape off leaks the markup, and we see it."""
    real = page_module._environment_jinja

    def unsafe():
        env = real()
        env.autoescape = False
        return env

    monkeypatch.setattr(page_module, "_environment_jinja", unsafe)
    results = copy.deepcopy(sample_results)
    results.update(curves=[], traces=[], lie=[], meshes=[], training=None)  # a check name holds the markup
    assert raw_markup(render_html(results))


def test_every_figure_has_a_caption_and_a_png(rendered_sample, sample_results):
    page = Page(rendered_sample.read_text(encoding="utf-8"))
    assert len(page.figures) == expected_figure_count(sample_results) == 10
    numbers = []
    for fig in page.figures:
        assert len(fig["imgs"]) == 1, fig["id"]
        src = fig["imgs"][0]
        assert src.startswith("data:image/png;base64,"), fig["id"]
        img = Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1])))
        assert img.format == "PNG" and img.width >= 300 and img.height >= 100, fig["id"]
        m = re.match(r"Figure (\d+)\. (.+)", fig["caption"])
        assert m and len(m.group(2)) > 40, fig
        numbers.append(int(m.group(1)))
    assert numbers == list(range(1, len(page.figures) + 1))


def test_summary_cells_show_the_worst_status(rendered_sample, sample_results):
    expected: dict[tuple, str] = {}
    for c in sample_results["checks"]:
        key = (c["model"], c["stage"], c["group"])
        if key not in expected or RANK[c["status"]] > RANK[expected[key]]:
            expected[key] = c["status"]
    groups = list(dict.fromkeys(c["group"] for c in sample_results["checks"]))
    rows = [r for r in Page(rendered_sample.read_text(encoding="utf-8")).summary if r]
    assert len(rows) == len({(m, s) for m, s, _ in expected})
    seen = 0
    for row in rows:
        (_, model), (_, stage), *cells = row
        for group, (cls, text) in zip(groups, cells):
            want = expected.get((model, stage, group))
            if want is None:
                assert "none" in cls and text == "not checked"
            else:
                assert cls.split() == ["cell", want], (model, stage, group, cls)
                seen += 1
    assert seen == len(expected)
    # the fixture has each status, so each colour is exercised
    assert set(expected.values()) == set(RANK)


def test_per_element_table_marks_exact_and_approximate(rendered_sample, sample_results):
    html = rendered_sample.read_text(encoding="utf-8")
    n_elements = sum(len(c.get("elements") or []) for c in sample_results["checks"])
    n_exact = sum(bool(e.get("exact")) for c in sample_results["checks"] for e in c.get("elements") or [])
    assert html.count('<span class="badge exact">exact</span>') == n_exact + 1  # +1 in the legend
    assert html.count('<span class="badge approx">approximate</span>') == n_elements - n_exact + 1


def test_training_tables_beside_the_paper(sample_results):
    results = {"schema": SCHEMA_ID, "training": {"tables": {"table2": copy.deepcopy(
        sample_results["training"]["tables"]["table2"])}}}
    html = render_html(results)
    row = re.search(r"<tr><td><b>MLP</b></td>(.*?)</tr>", html.split('id="table2"')[1], re.S).group(1)
    cells = re.findall(r'<td class="n[^"]*">([^<]*)</td>', row)
    ours = results["training"]["tables"]["table2"]["MLP"]
    # fixed (ours, paper), rotated (ours, paper), rotated / fixed (ours, paper), then extra keys
    assert cells[:6] == [fmt_num(ours["fixed_mm"]), "5.33", fmt_num(ours["rotated_mm"]), "143.1",
                         fmt_num(ours["rotated_mm"] / ours["fixed_mm"]), fmt_num(143.10 / 5.33)]
    assert cells[6] == fmt_num(ours["pa_mpvpe_mm"])
    assert 'data-absent="training.tables.table1"' in html and 'data-absent="training.tables.table3"' in html
    assert 'data-absent="training.curves"' in html


def test_minimal_results_say_what_is_absent():
    html = render_html({"schema": SCHEMA_ID})
    absent = set(re.findall(r'data-absent="([^"]+)"', html))
    assert {"checks", "curves", "traces", "lie", "meshes", "training", "environment", "precision"} <= absent
    assert Page(html).figures == []


def test_dollar_signs_in_names_are_drawn_literally():
    bad = r"net.$\frac$"
    trace = {"name": "t", "layers": [{"module": bad, "rel_error": 0.1, "status": "failed"}],
             "first_failure": bad}
    assert blame_figure(trace, 0).data_uri.startswith("data:image/png;base64,")
    # negative control: the same label handed to matplotlib unescaped does not draw
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    fig.add_subplot().set_title(bad)
    with pytest.raises(ValueError):
        fig.savefig(io.BytesIO(), format="png")


@pytest.mark.parametrize("x, text", [(None, "—"), (float("nan"), "NaN"), (float("inf"), "∞"), (0.0, "0"),
                                     (3, "3"), (0.25, "0.25"), (3.1e-7, "3.10e-07"), (2.5e8, "2.50e+08"),
                                     (True, "yes")])
def test_fmt_num(x, text):
    assert fmt_num(x) == text


# -- schema validation ---------------------------------------------------------------------------


def _mutate(results: dict, path: str, value) -> dict:
    out = copy.deepcopy(results)
    *head, last = re.findall(r"[^.\[\]]+", path)
    obj = out
    for key in head:
        obj = obj[int(key)] if key.isdigit() else obj[key]
    if value is KeyError:
        del obj[int(last) if last.isdigit() else last]
    else:
        obj[int(last) if last.isdigit() else last] = value
    return out


@pytest.mark.parametrize("path, value, needles", [
    ("schema", "eqcheck.results/2", ["schema", "'eqcheck.results/1'", "'eqcheck.results/2'"]),
    ("checks.3.status", "ok", ["checks[3].status", "one of 'passed'", "'ok'"]),
    ("checks.0.name", KeyError, ["checks[0].name", "required"]),
    ("checks.0.elements.2.rel_max", "small", ["checks[0].elements[2].rel_max", "a number", "'small' (str)"]),
    ("checks.0.elements.2.exact", "yes", ["checks[0].elements[2].exact", "true, false"]),
    ("checks.0.elements.2.worst_index", [0, 1.5], ["worst_index[1]", "an integer"]),
    ("curves.0.rel_error", [0.1], ["curves[0].rel_error", "73 values", "It has 1"]),
    ("traces.1.layers.0.module", 7, ["traces[1].layers[0].module", "a string"]),
    ("lie.0.value", KeyError, ["lie[0].value", "required"]),
    ("meshes.0.png_base64", "not base64!", ["meshes[0].png_base64", "base64"]),
    ("meshes.0.png_base64", base64.b64encode(b"GIF89a....").decode(), ["meshes[0].png_base64", "PNG"]),
    ("training.curves.EMLP.epoch", [1, 2], ["training.curves.EMLP", "equal length"]),
    ("training.tables.table2.MLP.fixed_mm", [1], ["training.tables.table2.MLP.fixed_mm", "a number"]),
    ("environment", ["x"], ["environment", "a JSON object"]),
    ("lie.0.value", "NaN!", ["lie[0].value", "\"nan\""]),
    ("checks", {"a": 1}, ["checks", "a JSON array"]),
])
def test_schema_errors_name_path_expected_and_found(sample_results, path, value, needles):
    bad = _mutate(sample_results, path, value)
    with pytest.raises(ResultsSchemaError) as info:
        eqcheck.report.validate_results(bad, source="sample.json")
    msg = str(info.value)
    assert msg.startswith("sample.json: ")
    for needle in needles:
        assert needle in msg, (needle, msg)
    assert "docs/RESULTS_SCHEMA.md" in msg


def test_fixture_is_valid_and_unknown_keys_are_kept(sample_results):
    results = copy.deepcopy(sample_results)
    results["future_section"] = {"anything": [1, 2]}
    results["checks"][0]["new_key"] = "x"
    assert eqcheck.report.validate_results(results) is results


def test_load_results_reports_missing_and_broken_files(tmp_path):
    with pytest.raises(ResultsNotFound, match="make verify"):
        load_results(tmp_path / "nope.json")
    broken = tmp_path / "broken.json"
    broken.write_text(SAMPLE.read_text(encoding="utf-8")[:500], encoding="utf-8")
    with pytest.raises(ResultsSchemaError, match=r"not valid JSON: .* line \d+, column \d+"):
        load_results(broken)
    assert load_results(SAMPLE)["schema"] == SCHEMA_ID


# -- writing -------------------------------------------------------------------------------------


def test_invalid_results_leave_the_old_page_untouched(tmp_path):
    out = render({"schema": SCHEMA_ID}, tmp_path / "new" / "dir")
    before = out.read_bytes()
    with pytest.raises(ResultsSchemaError):
        render({"schema": SCHEMA_ID, "checks": [{"name": "x", "status": "??"}]}, out.parent)
    assert out.read_bytes() == before
    assert [p.name for p in out.parent.iterdir()] == ["index.html"]
    with pytest.raises(InvalidArgument, match="must be a folder"):
        render({"schema": SCHEMA_ID}, out)


def test_autoescape_is_on():
    env = page_module._environment_jinja()
    assert env.autoescape is True
    assert env.from_string("{{ x }}").render(x="<b>") == "&lt;b&gt;"
    assert isinstance(env.undefined(), jinja2.Undefined)


# -- the command line ----------------------------------------------------------------------------


def test_cli_report_writes_the_page(tmp_path, capsys):
    results = tmp_path / "results.json"
    results.write_text(json.dumps({"schema": SCHEMA_ID, "checks": [
        {"name": "enc", "status": "passed", "model": "EMLP", "stage": "encoder", "group": "C8"}]}))
    assert main(["report", "--results", str(results), "--out", str(tmp_path / "out")]) == 0
    assert "wrote" in capsys.readouterr().out
    html = (tmp_path / "out" / "index.html").read_text(encoding="utf-8")
    assert "1 passed" in html


def test_cli_report_fails_clearly(tmp_path, capsys):
    assert main(["report", "--results", str(tmp_path / "missing.json"), "--out", str(tmp_path)]) == 2
    assert "not found" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": SCHEMA_ID, "curves": [{"angles_deg": [0], "rel_error": []}]}))
    assert main(["report", "--results", str(bad), "--out", str(tmp_path)]) == 2
    assert "curves[0].rel_error" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["report", "--out", str(tmp_path)])
    assert info.value.code == 2


def test_source_files_are_package_data():
    root = Path(page_module.__file__).parent / "templates"
    assert (root / "index.html").is_file() and (root / "report.css").is_file()


def test_environment_note_is_shown_under_the_title(rendered_sample, sample_results):
    html = rendered_sample.read_text(encoding="utf-8")
    header = html.split('<header class="top">', 1)[1].split("</header>", 1)[0]
    assert f'<div class="note">{sample_results["environment"]["note"].replace(chr(39), "&#39;")}</div>' in header


def test_checks_without_model_or_stage_are_one_summary_row_and_one_test_row_each():
    """No labels (a writer other than the plugin, which labels from the test id): the summary does
    not invent a stage from the file name (round two showed "test_models.py" as a stage); each
    test is still its own row in the Tests section."""
    checks = [{"name": n, "status": st, "group": "C4", "test": t} for n, st, t in (
        ("a", "passed", "tests/eqcheck/test_check.py::test_a"),
        ("b", "failed", "tests/eqcheck/test_controls.py::test_b"),
        ("c", "passed", None))]
    html = render_html({"schema": SCHEMA_ID, "checks": checks})
    rows = [r for r in Page(html).summary if r]
    assert [(r[0][1], r[1][1], r[2]) for r in rows] == [("—", "—", ("cell failed", "2 passed1 failed"))]
    assert html.count('<details class="test"') == 3


def test_checks_that_got_their_declared_status_are_shown_as_expected():
    """A negative control that fails as declared is 'as expected', not a red failure; a check
    that declared 'passed' and failed stays 'failed' (the declaration cannot hide a failure)."""
    from eqcheck.report.page import shown_status

    assert shown_status({"status": "failed", "expected": "failed"}) == "as expected"
    assert shown_status({"status": "untested", "expected": "untested"}) == "as expected"
    assert shown_status({"status": "failed", "expected": "passed"}) == "failed"
    assert shown_status({"status": "passed", "expected": "failed"}) == "passed"
    assert shown_status({"status": "failed"}) == "failed"


def test_degenerate_elements_and_coverage_are_shown():
    """Issue 18: the page says per element whether it was degenerate (moved the input by rounding
    only), per check how many elements were evidence and which generators were covered."""
    from eqcheck import C, ImageRotation, check_equivariance

    x = torch.randn(2, 1, 9, 9, generator=torch.Generator().manual_seed(0))
    act = ImageRotation(C(4))
    mixed = check_equivariance(lambda t: 2 * t, x, in_action=act, out_action=act, elements=[0, 1])
    identity_only = check_equivariance(lambda t: 2 * t, x, in_action=act, out_action=act, elements=[0],
                                       expected="untested")
    assert (mixed.status, identity_only.status) == ("passed", "untested")
    html = render_html({"schema": SCHEMA_ID, "checks": [mixed.to_json(), identity_only.to_json()]})
    assert html.count(">degenerate</span>") == 2  # the identity, in each check
    assert "1 informative element(s) of 2; 1 degenerate" in html
    assert "0 informative element(s) of 1; 1 degenerate" in html
    assert 'C4[1] (90°) <span class="badge passed">covered</span>' in html
    assert 'C4[1] (90°) <span class="badge failed">not covered</span>' in html
    assert "leaves the input unchanged" in html  # the untested check's reason, in words
    # an old record without the fields shows neither line (nothing is made up)
    old = {k: v for k, v in mixed.to_json().items() if k not in ("informative", "degenerate", "coverage")}
    html_old = render_html({"schema": SCHEMA_ID, "checks": [old]})
    assert "<dt>evidence</dt>" not in html_old and "<dt>coverage</dt>" not in html_old
