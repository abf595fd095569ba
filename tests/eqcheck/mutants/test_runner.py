"""The mutation runner end to end on a toy project: baseline + survey, one pytest subprocess per
mutant, killed vs survived, the atomic record, resuming, and a failing baseline refused."""

from __future__ import annotations

import json

import pytest

from eqcheck.mutants.record import format_score, load_record, score_table
from eqcheck.mutants.runner import MutationRunError, parse_plan, run_mutation

TOY = '''
import torch
import eqcheck
from eqcheck import SO2, RepAction, irrep

ACT = RepAction(3 * irrep(SO2(), 1), shape=(3, 2))


class Doubler(torch.nn.Module):
    """v -> 2 v on three SO(2) vectors."""

    def __init__(self):
        super().__init__()
        self.out_rep = 3 * irrep(SO2(), 1)

    def forward(self, v):
        return 2 * v


def test_quarter_turns_only():
    """Checks only 90 degrees: blind to anything that commutes with the quarter turns."""
    v = torch.randn(2, 3, 2, generator=torch.Generator().manual_seed(0))
    r = eqcheck.check_equivariance(Doubler(), v, ACT, ACT, elements=[SO2().element(degrees=90)], record=False)
    assert r.passed, eqcheck.format_result(r)
'''


def _run(tmp_path, **kw):
    lines = []
    record = run_mutation([parse_plan("Doubler=toy@test_toy.py")], ["test_toy.py"], kinds=["vector-bias", "vector-tanh"],
                          out=tmp_path / "reports" / "mutants.json", cwd=tmp_path, progress=False, echo=lines.append, **kw)
    return record, lines


def test_runner_scores_kills_and_survivors_and_resumes(tmp_path):
    (tmp_path / "test_toy.py").write_text(TOY)
    record, lines = _run(tmp_path)
    status = {r["id"]: r["status"] for r in record["runs"]}
    # a bias breaks 90 degrees; a component-wise tanh commutes with it (the suite cannot see it)
    assert status == {"Doubler/vector-bias": "killed", "Doubler/vector-tanh": "survived"}, lines
    killed = next(r for r in record["runs"] if r["status"] == "killed")
    assert killed["killed_by"] == ["test_toy.py::test_quarter_turns_only"] and killed["mutated_calls"] > 0
    assert "quarter turns" in next(r for r in record["runs"] if r["status"] == "survived")["breaks"]
    on_disk = json.loads((tmp_path / "reports" / "mutants.json").read_text())
    assert on_disk["schema"] == "eqcheck.mutants/1" and len(on_disk["runs"]) == 2
    row = score_table(on_disk["runs"])[0]
    assert (row["label"], row["killed"], row["scored"], row["score"]) == ("toy", 1, 2, 0.5)
    assert "Doubler/vector-tanh" in format_score(on_disk["runs"])
    assert not list((tmp_path / "reports").glob(".*tmp")), "atomic writes leave no temporary file"

    again, lines = _run(tmp_path)  # resumes: nothing re-run
    assert any("2 run(s) reused" in line for line in lines), lines
    assert [r["status"] for r in again["runs"]] == [r["status"] for r in record["runs"]]


def test_a_failing_baseline_is_refused(tmp_path):
    (tmp_path / "test_toy.py").write_text(TOY + "\n\ndef test_broken():\n    assert False\n")
    with pytest.raises(MutationRunError, match="fails in float32.*test_broken"):
        _run(tmp_path)
    assert load_record(tmp_path / "reports" / "mutants.json")["baselines"]["float32"]["exitstatus"] == 1


def test_plan_and_record_errors_say_the_fix(tmp_path):
    assert parse_plan("Encoder=encoder@a.py,b.py").first == ("a.py", "b.py")
    with pytest.raises(ValueError, match="Class"):
        parse_plan("=x")
    bad = tmp_path / "m.json"
    bad.write_text('{"schema": "other"}')
    with pytest.raises(ValueError, match="--fresh"):
        load_record(bad)
    with pytest.raises(ValueError, match="test selection"):
        run_mutation([parse_plan("Doubler")], [], out=bad)


def test_a_targets_own_tests_run_first_even_inside_a_selected_folder(tmp_path):
    from eqcheck.mutants.runner import _expanded

    for name in ("test_a.py", "test_b.py", "helper.py"):
        (tmp_path / "suite" / name).parent.mkdir(exist_ok=True)
        (tmp_path / "suite" / name).write_text("")
    first = ["suite/test_b.py"]
    assert _expanded(["suite", "-q"], first, tmp_path) == ["suite/test_a.py", "suite/test_b.py", "-q"]
    assert _expanded(["suite"], [], tmp_path) == ["suite"]  # nothing to put first: left to pytest


def test_cli_mutate_refuses_bad_arguments_with_status_2(capsys):
    from eqcheck.cli import main

    assert main(["mutate", "--target", "a:b:c", "--", "tests"]) == 2
    assert "Class:submodule.path" in capsys.readouterr().err
    assert main(["mutate", "--target", "Encoder", "--kinds", "fibre-swap", "--", "tests"]) == 2
    assert "known kinds" in capsys.readouterr().err
    assert main(["mutate", "--target", "Encoder"]) == 2
    assert "after --" in capsys.readouterr().err
