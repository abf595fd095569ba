"""The eqcheck pytest plugin, run in a subprocess with pytester: options, recording, results.json."""

from __future__ import annotations

import json

import pytest

CHECKS = """
import pytest
import torch
import eqcheck
from eqcheck import C, ImageRotation, check_equivariance

ROT = ImageRotation(C(4))


def test_good():
    r = check_equivariance(lambda x: x * 2, torch.rand(1, 1, 5, 5), ROT, ROT, name="double")
    assert r.passed


def test_bad_and_traced():
    r = check_equivariance(lambda x: x[..., 0:1, :].expand_as(x).clone(), torch.rand(1, 1, 5, 5), ROT, ROT,
                           name="first row", expected="failed")
    assert r.status == "failed"
    eqcheck.trace_equivariance(torch.nn.Identity(), torch.rand(1, 1, 5, 5), C(4).element(index=1),
                               in_action=ROT)


def test_defaults_reach_the_checks(eqcheck_seed):
    from eqcheck import SO2, RepAction, irrep
    act = RepAction(irrep(SO2(), 1))
    r = check_equivariance(lambda v: v, torch.randn(2, 2), act, act, name="seeded", n_samples=2)
    assert r.seed == eqcheck_seed


@pytest.mark.eqcheck_no_record
def test_unrecorded():
    assert check_equivariance(lambda x: x, torch.rand(1, 1, 5, 5), ROT, ROT, name="hidden").passed
"""


def _results(pytester, where="out"):
    return json.loads((pytester.path / where / "results.json").read_text())


def test_results_json_is_written_with_every_check(pytester):
    pytester.makepyfile(test_checks=CHECKS)
    res = pytester.runpytest_subprocess("--eqcheck-report-dir", "out", "--eqcheck-seed", "7",
                                        "--eqcheck-dtype", "float64", "-p", "no:cacheprovider")
    res.assert_outcomes(passed=4)
    doc = _results(pytester)
    assert doc["schema"] == "eqcheck.results/1"
    env = doc["environment"]
    for key in ("python", "torch", "numpy", "platform", "cpu", "git_commit", "seed", "hypothesis_profile"):
        assert key in env
    assert env["seed"] == 7
    by_name = {c["name"]: c for c in doc["checks"]}
    assert set(by_name) == {"double", "first row", "seeded"}
    assert by_name["double"]["status"] == "passed" and by_name["first row"]["status"] == "failed"
    assert by_name["double"]["test"] == "test_checks.py::test_good"
    assert by_name["double"]["dtype"] == "float64"  # --eqcheck-dtype
    assert by_name["seeded"]["seed"] == 7  # --eqcheck-seed, also the fixture
    assert len(doc["traces"]) == 1 and doc["traces"][0]["test"] == "test_checks.py::test_bad_and_traced"
    for section in ("curves", "lie", "meshes", "training"):
        assert section in doc
    assert by_name["first row"]["expected"] == "failed"
    assert by_name["double"]["test_outcome"] == "passed" and doc["traces"][0]["test_outcome"] == "passed"
    res.stdout.fnmatch_lines(["eqcheck: 3 checks in 3 tests (1 failed (1 expected), 2 passed), 1 traces -> *results.json"])
    assert not list((pytester.path / "out").glob(".results.json.*"))  # no temp file left behind


HYPOTHESIS = """
import pytest
import torch
from hypothesis import example, given, settings, strategies as st
from eqcheck import C, ImageRotation, assert_equivariant, check_equivariance

ROT = ImageRotation(C(4))


class Blur(torch.nn.Module):
    def forward(self, x):
        return x + x.roll(1, -1) + x.roll(-1, -1) + x.roll(1, -2) + x.roll(-1, -2)


class Lean(Blur):
    def forward(self, x):
        return x + 2 * x.roll(1, -1)


@pytest.mark.parametrize("model", [Blur(), Lean()])
@settings(max_examples=6, derandomize=True, database=None)
@example(k=0)
@given(k=st.integers(0, 3))
def test_quarter_turns(model, k):  # k=0, the identity alone, is degenerate: untested, allowed here
    assert_equivariant(model, torch.arange(25.0).reshape(1, 1, 5, 5), ROT, ROT, elements=[k], allow_untested=True)


@pytest.mark.parametrize("model", ["emlp", "mlp"])
def test_named(model):
    check_equivariance(lambda x: x, torch.rand(1, 1, 5, 5), ROT, ROT)


def test_labelled_by_the_caller():
    check_equivariance(lambda x: x, torch.rand(1, 1, 5, 5), ROT, ROT, model="Mine", stage="mine")
"""


def test_checks_are_labelled_from_the_test_and_hypothesis_examples_are_marked(pytester):
    """Model and stage from the test's id and parameters when the check gives none; each check
    made under hypothesis carries its phase; the example hypothesis reported is marked with its
    text (on the last check of the final replay that failed)."""
    pytester.makepyfile(test_h=HYPOTHESIS)
    res = pytester.runpytest_subprocess("--eqcheck-report-dir", "out", "-p", "no:cacheprovider")
    res.assert_outcomes(passed=4, failed=1)
    checks = _results(pytester)["checks"]
    by_test: dict = {}
    for c in checks:
        by_test.setdefault(c["test"], []).append(c)
    blur, lean = by_test["test_h.py::test_quarter_turns[model0]"], by_test["test_h.py::test_quarter_turns[model1]"]
    assert {(c["model"], c["stage"]) for c in blur} == {("Blur", "quarter turns")}
    assert {(c["model"], c["stage"]) for c in lean} == {("Lean", "quarter turns")}
    assert all(c["labels_from_test"] == ["stage", "model"] for c in blur + lean)
    assert blur[0]["hypothesis"] == {"phase": "final"}  # the explicit @example runs first
    assert {c["hypothesis"]["phase"] for c in blur[1:]} == {"search"}
    marked = [c for c in lean if "falsifying" in c["hypothesis"]]
    assert len(marked) == 1 and marked[0] is lean[-1] and marked[0]["status"] == "failed"
    assert marked[0]["hypothesis"]["phase"] == "final"
    assert marked[0]["hypothesis"]["falsifying"].startswith("test_quarter_turns(")
    assert "k=1" in marked[0]["hypothesis"]["falsifying"]  # shrunk to the first quarter turn
    assert [c["model"] for t in ("test_h.py::test_named[emlp]", "test_h.py::test_named[mlp]")
            for c in by_test[t]] == ["emlp", "mlp"]
    (mine,) = by_test["test_h.py::test_labelled_by_the_caller"]
    assert (mine["model"], mine["stage"]) == ("Mine", "mine") and "labels_from_test" not in mine
    assert "hypothesis" not in mine


def test_a_full_disk_at_session_end_is_one_line(pytester):
    """results.json cannot be written (the storage refuses): one red line, no INTERNALERROR."""
    pytester.makeconftest("""
import errno, os
from eqcheck.results import recorder

def refuse(path, text, **kw):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

recorder.atomic_write_text = refuse
""")
    pytester.makepyfile(test_checks=CHECKS)
    res = pytester.runpytest_subprocess("--eqcheck-report-dir", "out", "-p", "no:cacheprovider", "-k", "good")
    res.assert_outcomes(passed=1, deselected=3)
    assert res.ret == 0 and "INTERNALERROR" not in res.stdout.str() + res.stderr.str()
    res.stdout.fnmatch_lines(["eqcheck: results.json not written: no space left on * writing *out/results.json*"])
    assert not (pytester.path / "out" / "results.json").exists()


def test_conflicting_flags_are_a_usage_error(pytester):
    res = pytester.runpytest_inprocess("--eqcheck-no-report", "--eqcheck-report-dir", "x")
    assert res.ret == pytest.ExitCode.USAGE_ERROR
    res.stderr.fnmatch_lines(["*--eqcheck-no-report and --eqcheck-report-dir=x conflict*"])
    res = pytester.runpytest_inprocess("--eqcheck-seed", "-1")
    assert res.ret == pytest.ExitCode.USAGE_ERROR


def test_inner_sessions_do_not_leak_their_defaults(pytester):
    from eqcheck.results import recorder as collect

    before = (collect.get_default("seed"), collect.get_default("dtype"))
    pytester.makepyfile(test_plain="def test_nothing():\n    assert True\n")
    pytester.runpytest_inprocess("--eqcheck-seed", "123", "--eqcheck-dtype", "float64").assert_outcomes(passed=1)
    assert (collect.get_default("seed"), collect.get_default("dtype")) == before


def test_no_report_writes_nothing(pytester):
    pytester.makepyfile(test_checks=CHECKS)
    res = pytester.runpytest_inprocess("--eqcheck-no-report", "-k", "good")
    res.assert_outcomes(passed=1, deselected=3)
    assert not (pytester.path / "reports").exists()


def test_a_run_without_checks_leaves_results_alone(pytester):
    pytester.makepyfile(test_plain="def test_nothing():\n    assert True\n")
    (pytester.path / "reports").mkdir()
    (pytester.path / "reports" / "results.json").write_text('{"keep": true}')
    res = pytester.runpytest_inprocess()
    res.assert_outcomes(passed=1)
    assert json.loads((pytester.path / "reports" / "results.json").read_text()) == {"keep": True}


def test_options_are_in_one_group(pytester):
    res = pytester.runpytest_inprocess("--help")
    res.stdout.fnmatch_lines(["eqcheck: equivariance checks and their results JSON:",
                              "*--eqcheck-report-dir=DIR*", "*--eqcheck-dtype*", "*--eqcheck-seed=N*",
                              "*--eqcheck-no-report*"])
    res = pytester.runpytest_inprocess("--markers")
    res.stdout.fnmatch_lines(["@pytest.mark.equivariance:*"])


#: Mutant sessions run in subprocesses: they import torch, which cannot be imported again inside
#: an in-process inner session once pytester has rolled sys.modules back.
MUTANT_SUITE = """
import torch
import eqcheck
from eqcheck import SO2, RepAction, irrep

ACT = RepAction(2 * irrep(SO2(), 1), shape=(2, 2))


class Scale(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.out_rep = 2 * irrep(SO2(), 1)

    def forward(self, v):
        return 3 * v


def test_scale_is_equivariant():
    v = torch.randn(1, 2, 2, generator=torch.Generator().manual_seed(0))
    assert eqcheck.check_equivariance(Scale(), v, ACT, ACT, n_samples=3, seed=0, record=False).passed
"""


def test_mutant_option_breaks_the_module_and_logs_what_happened(pytester):
    pytester.makepyfile(test_scale=MUTANT_SUITE)
    pytester.runpytest_subprocess("--eqcheck-no-report").assert_outcomes(passed=1)  # unmutated: passes
    res = pytester.runpytest_subprocess("--eqcheck-no-report", "--eqcheck-mutant=Scale/vector-bias",
                                       "--eqcheck-mutant-log=log.json")
    res.assert_outcomes(failed=1)
    res.stdout.fnmatch_lines(["eqcheck mutant Scale/vector-bias: mutated * calls"])
    log = json.loads((pytester.path / "log.json").read_text())
    assert log["mutant"] == "Scale/vector-bias" and log["stats"]["mutated"] > 0
    assert log["failed"] == ["test_scale.py::test_scale_is_equivariant"] and log["exitstatus"] == 1
    # the hooks went away with the session
    pytester.runpytest_subprocess("--eqcheck-no-report").assert_outcomes(passed=1)


def test_mutant_survey_lists_the_applicable_mutants(pytester):
    pytester.makepyfile(test_scale=MUTANT_SUITE)
    res = pytester.runpytest_subprocess("--eqcheck-no-report", "--eqcheck-mutant-survey=Scale",
                                       "--eqcheck-mutant-kinds=vector-bias,vector-tanh", "--eqcheck-mutant-log=s.json")
    res.assert_outcomes(passed=1)
    survey = json.loads((pytester.path / "s.json").read_text())["survey"]
    assert sorted(survey["Scale"]) == ["Scale/vector-bias", "Scale/vector-tanh"]


def test_conflicting_mutant_options_are_a_usage_error(pytester):
    res = pytester.runpytest_subprocess("--eqcheck-mutant=Scale/vector-bias", "--eqcheck-mutant-survey=Scale")
    assert res.ret == pytest.ExitCode.USAGE_ERROR
    res.stderr.fnmatch_lines(["*conflict*"])
