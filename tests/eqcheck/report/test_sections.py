"""The report's newer sections: stage-level blame with submodules one click away, curves that say
their inputs, the relative Lie derivative, the mutation score and the performance section (both
read from files beside the results, absent or unreadable said on the page)."""

from __future__ import annotations

import copy
import json
import re

from eqcheck.report import render
from eqcheck.report.page import render_html
from eqcheck.report.sections import stage_levels

from .conftest import XSS

MINIMAL = {"schema": "eqcheck.results/1", "checks": []}


def _trace(first="stages.encoder.net.3"):
    names = ["stages.encoder.net.0", "stages.encoder.net.3", "stages.encoder", "stages.vector_map",
             "stages.decoder", "(model)"]
    layers = [{"module": n, "rel_error": 0.1 * (i + 1), "status": "failed" if i >= 1 else "passed"}
              for i, n in enumerate(names)]
    return {"name": "toy trace", "element": "C8[1] (45°)", "layers": layers, "first_failure": first}


def test_stage_levels_keep_the_stages_and_put_submodules_under_them():
    lv = stage_levels(_trace())
    assert [s["short"] for s in lv["stages"]] == ["encoder", "vector_map", "decoder", "(model)"]
    assert lv["prefix"] == "stages." and lv["nested"]
    enc = lv["stages"][0]
    assert [c["short"] for c in enc["children"]] == ["net.0", "net.3"]
    assert enc["failure_inside"] == "stages.encoder.net.3"
    assert lv["stages"][1]["children"] == [] and lv["stages"][1]["failure_inside"] is None


def test_flat_traces_stay_flat():
    flat = {"name": "f", "layers": [{"module": "a"}, {"module": "b.c"}], "first_failure": None}
    lv = stage_levels(flat)
    assert not lv["nested"] and [s["short"] for s in lv["stages"]] == ["a", "b.c"]


def test_blame_opens_at_stage_level_with_every_module_one_click_away():
    html = render_html({**MINIMAL, "traces": [_trace()]})
    assert html.count('id="fig-blame-') == 1  # one visible figure per trace: the stage level
    details = html[html.index('<details class="submodules"'):]
    details = details[:details.index("</details>")]
    assert "All 6 traced modules" in details and ">net.3 <span" in details and "<figure" not in details
    stage_table = html[html.index('<table class="trace stages">'):]
    stage_table = stage_table[:stage_table.index("</table>")]
    assert "first failure inside: stages.encoder.net.3" in stage_table
    assert "net.0" not in stage_table  # the submodules are not at stage level
    assert ">vector_map<" in stage_table


def test_curve_captions_say_which_inputs_were_used():
    curve = {"stage": "end to end", "model": "EMLP", "angles_deg": [0, 45, 90], "rel_error": [0.0, 0.1, 1e-7]}
    exact = {**curve, "inputs": f"hand rendered at each pose {XSS}"}
    html = render_html({**MINIMAL, "curves": [curve, exact]})
    captions = re.findall(r"<figcaption>(.*?)</figcaption>", html, flags=re.S)
    assert len(captions) == 2  # one figure per (stage, inputs): never two kinds of input on one axis
    assert "Inputs: not stated by the results" in captions[0]
    assert "Inputs: hand rendered at each pose &lt;img" in captions[1] and XSS not in html


def test_lie_bars_are_relative_when_the_results_carry_it():
    lie = [{"model": "EMLP", "layer": "(model)", "value": 39.2, "relative": 0.02, "scale": 1960.0},
           {"model": "MLP", "layer": "(model)", "value": 1.6, "relative": 0.05, "scale": 32.0}]
    html = render_html({**MINIMAL, "lie": lie})
    assert "Bars are relative" in html and "<b>0.02</b>" in html and "1.96e+03" in html
    absolute = render_html({**MINIMAL, "lie": [{k: v for k, v in e.items() if k == "model" or k in ("layer", "value")}
                                               for e in lie]})
    assert "Bars are absolute" in absolute


def _mutants(survivor_breaks=XSS):
    runs = [
        {"id": "Encoder/fibre-pair-swap", "label": "encoder", "kind": "fibre-pair-swap", "dtype": "float32",
         "status": "killed", "breaks": "wrong at 45 deg", "killed_by": ["properties/test_encoder.py::t"]},
        {"id": "Encoder/fibre-x5", "label": "encoder", "kind": "fibre-x5", "dtype": "float32",
         "status": "survived", "breaks": survivor_breaks, "killed_by": []},
        {"id": "Decoder/point-tanh", "label": "decoder", "kind": "point-tanh", "dtype": "float64",
         "status": "killed", "breaks": "generic rotations", "killed_by": ["properties/test_decoder.py::t"]},
    ]
    return {"schema": "eqcheck.mutants/1", "updated": "2026-12-15T02:00:00Z", "baselines": {}, "runs": runs,
            "last_run": {"seconds": 321.0, "jobs": 2}}


def test_mutation_table_from_mutants_json_beside_the_results(tmp_path):
    (tmp_path / "mutants.json").write_text(json.dumps(_mutants()))
    html = render(copy.deepcopy(MINIMAL), tmp_path).read_text(encoding="utf-8")
    table = html[html.index('id="mutants-table"'):]
    table = table[:table.index("</table>")]
    assert re.search(r"<b>encoder</b></td><td>float32</td><td class=\"n\">1</td>", table)
    assert "50%" in table and "100%" in table and "Encoder/fibre-x5" in table
    assert "2 of 3 killed (67%)" in html
    assert XSS not in html and "&lt;img src=x" in html  # a mutant's text is escaped like any other


def test_mutation_and_bench_sections_absent_or_unreadable(tmp_path):
    html = render(copy.deepcopy(MINIMAL), tmp_path).read_text(encoding="utf-8")
    assert 'data-absent="mutants"' in html and 'data-absent="bench"' in html
    (tmp_path / "mutants.json").write_text("{not json")
    (tmp_path / "bench.json").write_text(json.dumps({"schema": "something/9"}))
    html = render(copy.deepcopy(MINIMAL), tmp_path).read_text(encoding="utf-8")
    assert "Unreadable: mutants.json is not readable JSON" in html
    assert "Unreadable: bench.json is not an eqhand.bench/1 record (found schema &#39;something/9&#39;)" in html


def test_performance_section_from_bench_json(tmp_path):
    bench = {"schema": "eqhand.bench/1", "created": "2026-12-15T01:00:00Z", "complete": False, "threads": 2,
             "machine": {"cpu": "Xeon", "cores": 2}, "ceiling": {"kind": "float32 matmul", "n": 2048, "gflops": 286.0},
             "targets": [{"name": "EMLP speed-up", "value": 120.0, "target": 100.0, "unit": "x", "met": True},
                         {"name": f"export {XSS}", "value": 2.0, "target": 3.0, "unit": "x", "met": False}],
             "benchmarks": [{"name": "benchmarks/test_x.py::test_step", "group": "train", "min_s": 0.01,
                             "median_s": 0.012, "rounds": 20}]}
    (tmp_path / "bench.json").write_text(json.dumps(bench))
    html = render(copy.deepcopy(MINIMAL), tmp_path).read_text(encoding="utf-8")
    assert "286 GFLOP/s" in html and "not every standard section" in html
    targets = html[html.index('id="bench-targets"'):]
    targets = targets[:targets.index("</table>")]
    assert targets.count("badge passed") == 1 and targets.count("badge failed") == 1
    assert "test_step" in html and XSS not in html
