"""A JSON document's own checksum (eqcheck.util.json_digest): intact documents verify, changed ones do not."""

import json

import pytest

from eqcheck.util.json_digest import DIGEST_KEY, digest_problem, with_digest

DOC = {"schema": "eqcheck.results/1", "checks": [{"name": "enc", "max_error": 1.25e-07, "status": "passed"}],
       "created": "2026-12-21T00:00:00Z"}


def test_a_written_document_verifies_after_a_round_trip():
    text = json.dumps(with_digest(DOC), indent=1)
    back = json.loads(text)
    assert back[DIGEST_KEY] and digest_problem(back) is None
    assert digest_problem(DOC) is None  # a document without a checksum (an older file) is not refused


@pytest.mark.parametrize("edit", [
    lambda d: d["checks"][0].update(max_error=1.35e-07),  # one digit
    lambda d: d["checks"][0].update(status="failed"),
    lambda d: d.update(extra=1),
    lambda d: d.pop("created"),
])
def test_any_change_is_a_problem(edit):
    doc = json.loads(json.dumps(with_digest(DOC)))
    edit(doc)
    assert "does not match the SHA-256 it carries" in digest_problem(doc)


def test_a_damaged_results_file_is_refused_by_the_report(tmp_path):
    from eqcheck.report.schema import ResultsSchemaError, load_results
    from eqcheck.results.recorder import write_results

    path = write_results(tmp_path / "results.json", DOC)
    assert load_results(path)["checks"][0]["max_error"] == 1.25e-07  # exact by construction: a JSON literal read back
    path.write_text(path.read_text().replace("1.25e-07", "1.35e-07"))
    with pytest.raises(ResultsSchemaError, match=r"results.json: its content does not match the SHA-256"):
        load_results(path)
