"""The eqcheck pytest plugin (entry point ``pytest11``).

Registers the ``equivariance`` marker and the hypothesis profiles:

* ``EQCHECK_PROFILE=fast`` (default): few examples, for ``make verify``;
* ``EQCHECK_PROFILE=thorough``: many examples, for nightly runs.

Records every check: each test runs inside :func:`eqcheck.results.recorder.recording` labelled with its node
id (tests marked ``eqcheck_no_record`` excepted), so every :class:`~eqcheck.CheckResult`, :class:`~eqcheck.TraceResult` and
:class:`~eqcheck.LieResult` made during the test (setup and teardown included) is kept. At the end
of the session, when anything was recorded, ``<report dir>/results.json`` is written atomically
(schema ``eqcheck.results/1``, docs/RESULTS_SCHEMA.md; each record also gets ``test_outcome``, the
outcome of the test that made it) and, if :mod:`eqcheck.report` is installed,
``eqcheck.report.render(results, report_dir)`` writes ``index.html`` next to it. A run that records
nothing (plain unit tests) leaves an earlier results.json alone; one whose results.json cannot be
written (a full disk, a read-only folder) says so in one line at the end, not with a traceback.

Each record names its test as the report lists it: a check that gives no ``model`` / ``stage`` is
labelled from the test's id and parameters (:func:`labels_of_test`; ``labels_from_test`` says so),
a check made under hypothesis carries ``hypothesis.phase`` (``final`` for explicit examples and the
replay of the example hypothesis reports, ``search`` otherwise), and the example a failed test
reported is attached to its last final check as ``hypothesis.falsifying``.

Options (group ``eqcheck``; see ``pytest --help``):

* ``--eqcheck-report-dir DIR``: where results.json goes (default ``reports/`` under the rootdir);
* ``--eqcheck-dtype float32|float64``: the dtype of checks that do not set one;
* ``--eqcheck-seed N``: the seed of checks that do not set one (default 0), also the
  ``eqcheck_seed`` fixture;
* ``--eqcheck-no-report``: record nothing to disk (conflicts with ``--eqcheck-report-dir``).
* ``--eqcheck-mutant=ID``: run the session with one equivariance mutant installed (e.g.
  ``Encoder/fibre-pair-swap``; :mod:`eqcheck.mutants`): the suite should fail;
  ``--eqcheck-mutant-survey=TARGET`` (repeatable) lists the mutants that apply to the modules the
  tests run; ``--eqcheck-mutant-kinds=a,b`` limits the survey; ``--eqcheck-mutant-log=FILE``
  writes what happened (mutated calls, failed tests, survey) as JSON, for ``eqcheck mutate``.

In a conftest.py:

.. code-block:: python

    def test_encoder(eqcheck_seed):
        result = eqcheck.check_equivariance(encoder, x, seed=eqcheck_seed)  # recorded
        assert result.passed
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from eqcheck.results import recorder as collect

_STATE = pytest.StashKey["_EqcheckState"]()
_MUTATION = pytest.StashKey[Any]()


class _EqcheckState:
    def __init__(self, report_dir: Path | None, seed: int, dtype: str | None):
        self.report_dir = report_dir
        self.seed = seed
        self.dtype = dtype
        self.collector = collect.Collector()
        self.written: Path | None = None
        self.html: Path | None = None
        self.problem: str | None = None
        self.saved_defaults = {k: collect.get_default(k) for k in ("seed", "dtype")}
        self.outcomes: dict[str, str] = {}
        self.falsifying: dict[str, str] = {}


def _register_hypothesis_profiles() -> None:
    from hypothesis import HealthCheck, settings

    common = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    settings.register_profile("fast", max_examples=8, derandomize=True, **common)
    settings.register_profile("thorough", max_examples=200, **common)
    name = os.environ.get("EQCHECK_PROFILE", "fast")
    if name not in ("fast", "thorough"):
        raise pytest.UsageError(
            f"EQCHECK_PROFILE must be 'fast' or 'thorough', got {name!r}"
        )
    settings.load_profile(name)


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("eqcheck", "eqcheck: equivariance checks and their results JSON")
    group.addoption(
        "--eqcheck-report-dir", dest="eqcheck_report_dir", default=None, metavar="DIR",
        help="folder for results.json (and index.html when eqcheck.report is installed); "
             "default: reports/ under the rootdir",
    )
    group.addoption(
        "--eqcheck-dtype", dest="eqcheck_dtype", default=None, choices=("float32", "float64"),
        help="dtype of every check that does not set one (default: the inputs' dtype)",
    )
    group.addoption(
        "--eqcheck-seed", dest="eqcheck_seed", default=None, type=int, metavar="N",
        help="seed of every check that does not set one, and of the eqcheck_seed fixture (default 0)",
    )
    group.addoption(
        "--eqcheck-no-report", dest="eqcheck_no_report", action="store_true", default=False,
        help="do not write results.json (nor index.html)",
    )
    group.addoption(
        "--eqcheck-mutant", dest="eqcheck_mutant", default=None, metavar="ID",
        help="install one equivariance mutant for the whole session, e.g. Encoder/fibre-pair-swap "
             "(<target class>[:<submodule path>]/<kind>; kinds in eqcheck.mutants.kinds)",
    )
    group.addoption(
        "--eqcheck-mutant-survey", dest="eqcheck_mutant_survey", action="append", default=None, metavar="TARGET",
        help="record the mutants that apply to the modules matching TARGET that the tests run (repeatable)",
    )
    group.addoption(
        "--eqcheck-mutant-kinds", dest="eqcheck_mutant_kinds", default=None, metavar="KIND,KIND",
        help="limit --eqcheck-mutant-survey to these kinds",
    )
    group.addoption(
        "--eqcheck-mutant-log", dest="eqcheck_mutant_log", default=None, metavar="FILE",
        help="write the mutant's statistics, the failed tests and the survey to FILE (JSON, atomically)",
    )


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "equivariance: an equivariance property suite (select with `pytest -m equivariance`)",
    )
    config.addinivalue_line(
        "markers",
        "eqcheck_no_record: do not record this test's checks in results.json (e.g. eqcheck's own "
        "unit tests, whose deliberately broken functions are no claim about the project)",
    )
    _register_hypothesis_profiles()
    report_dir_opt = config.getoption("eqcheck_report_dir", None)
    no_report = config.getoption("eqcheck_no_report", False)
    if no_report and report_dir_opt is not None:
        raise pytest.UsageError(
            f"--eqcheck-no-report and --eqcheck-report-dir={report_dir_opt} conflict: the first writes "
            "no results, the second says where to write them; drop one of them"
        )
    seed = config.getoption("eqcheck_seed", None)
    seed = 0 if seed is None else seed
    if seed < 0:
        raise pytest.UsageError(f"--eqcheck-seed must be >= 0, got {seed}")
    dtype = config.getoption("eqcheck_dtype", None)
    if no_report:
        report_dir = None
    elif report_dir_opt is None:
        report_dir = Path(config.rootpath) / "reports"
    else:
        report_dir = Path(config.invocation_params.dir) / report_dir_opt
    config.stash[_STATE] = _EqcheckState(report_dir, seed, dtype)
    collect.set_defaults(seed=seed, dtype=dtype)
    _configure_mutation(config)


def _configure_mutation(config: pytest.Config) -> None:
    mutant = config.getoption("eqcheck_mutant", None)
    survey = config.getoption("eqcheck_mutant_survey", None)
    kinds = config.getoption("eqcheck_mutant_kinds", None)
    log = config.getoption("eqcheck_mutant_log", None)
    if not (mutant or survey or log):
        return
    if hasattr(config, "workerinput") and log:  # an xdist worker: the controller logs
        log = None
    from eqcheck.mutants.session import MutationSession

    try:
        session = MutationSession(mutant, survey, kinds.split(",") if kinds else None, log)
    except ValueError as e:
        raise pytest.UsageError(str(e)) from None
    config.stash[_MUTATION] = session
    if mutant:  # a kill needs one failing example, not a shrunk one: shrinking costs minutes per mutant
        from hypothesis import Phase, settings

        settings.register_profile("eqcheck-mutant", parent=settings.get_profile(settings.get_current_profile_name()),
                                  phases=[Phase.explicit, Phase.generate], database=None)
        settings.load_profile("eqcheck-mutant")


def pytest_unconfigure(config: pytest.Config) -> None:
    state = config.stash.get(_STATE, None)
    if state is not None:  # an in-process inner session (pytester) must not leak its defaults
        collect.set_defaults(**state.saved_defaults)
    mutation = config.stash.get(_MUTATION, None)
    if mutation is not None:  # the global hooks must not outlive the session
        mutation.close()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Any:
    state = item.config.stash.get(_STATE, None)
    if state is None:
        yield
        return
    if item.get_closest_marker("eqcheck_no_record") is not None:
        with collect.recording(test=item.nodeid, into=collect.Collector()):  # recorded, then dropped
            yield
        return
    with collect.recording(test=item.nodeid, into=state.collector, labels=labels_of_test(item)):
        yield


def _is_module(value: Any) -> bool:
    """A ``torch.nn.Module`` instance, told without importing torch."""
    return any(c.__name__ == "Module" and c.__module__.startswith("torch.nn") for c in type(value).__mro__)


def labels_of_test(item: pytest.Item) -> dict[str, str]:
    """The ``model`` and ``stage`` a test's checks get when they name none: the stage is the test
    function's name without ``test_`` (``test_invariant_score`` -> ``invariant score``); the
    model is the class of a parameter that is a torch module, else the value of a parameter
    named ``model``, else the test's parameter id (``test_x[BrokenNet-float32]`` -> ``BrokenNet-float32``)."""
    name = getattr(item, "originalname", None) or item.name.split("[", 1)[0]
    stage = name[len("test_"):] if name.startswith("test_") else name
    labels = {"stage": stage.replace("_", " ").strip() or name}
    callspec = getattr(item, "callspec", None)
    if callspec is not None:
        params = getattr(callspec, "params", {}) or {}
        modules = [type(v).__name__ for v in params.values() if _is_module(v)]
        if modules:
            labels["model"] = "+".join(modules)
        elif isinstance(params.get("model"), (str, int, float)):
            labels["model"] = str(params["model"])
        elif getattr(callspec, "id", None):
            labels["model"] = callspec.id
    return labels


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Any:
    outcome = yield
    state = item.config.stash.get(_STATE, None)
    report = outcome.get_result()
    mutation = item.config.stash.get(_MUTATION, None)
    if mutation is not None:
        mutation.outcome(item.nodeid, report.when, report.outcome)
    if state is not None and (report.when == "call" or report.outcome != "passed"):
        previous = state.outcomes.get(item.nodeid)
        if previous in (None, "passed"):  # the first non-passing phase wins
            state.outcomes[item.nodeid] = report.outcome
    if state is not None and call.excinfo is not None and report.when == "call":
        example = falsifying_example(call.excinfo.value)
        if example:
            state.falsifying[item.nodeid] = example


#: How hypothesis's notes introduce the example it reports (6.1xx: "Failing test case"; older: "Falsifying example").
_EXAMPLE_NOTES = ("Failing test case: ", "Falsifying example: ", "Failing explicit example: ",
                  "Falsifying explicit example: ")
#: The longest example text kept (a tensor's or a module's repr can be long).
MAX_EXAMPLE_CHARS = 2000


def falsifying_example(exc: BaseException) -> str | None:
    """The example hypothesis reports for a failed test (``test_x(g=..., x=...)``, from the notes it
    adds to the exception, or to the first of an exception group's), without the note's first
    words; None if there is none."""
    todo = [exc]
    while todo:
        e = todo.pop(0)
        for note in getattr(e, "__notes__", None) or []:
            text = str(note)
            for head in _EXAMPLE_NOTES:
                if text.startswith(head):
                    text = text[len(head):].strip()
                    return text if len(text) <= MAX_EXAMPLE_CHARS else text[:MAX_EXAMPLE_CHARS] + " ..."
        todo.extend(getattr(e, "exceptions", ()) or ())
    return None


def _mark_falsifying(checks: list[dict[str, Any]], falsifying: dict[str, str]) -> None:
    """Give the check that hypothesis's reported example made (the last check of its test made
    while hypothesis replayed it, ``hypothesis.phase == "final"``, that did not pass) the
    example's text, as ``hypothesis.falsifying``."""
    for test, text in falsifying.items():
        final = [c for c in checks if c.get("test") == test and (c.get("hypothesis") or {}).get("phase") == "final"
                 and c.get("status") != "passed"]
        if final:
            final[-1]["hypothesis"] = dict(final[-1]["hypothesis"], falsifying=text)


@pytest.fixture
def eqcheck_seed(request: pytest.FixtureRequest) -> int:
    """The session's ``--eqcheck-seed`` (default 0)."""
    return request.config.stash[_STATE].seed


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    mutation = session.config.stash.get(_MUTATION, None)
    if mutation is not None:
        mutation.finish(exitstatus)
    state = session.config.stash.get(_STATE, None)
    if state is None or state.report_dir is None or len(state.collector) == 0:
        return
    if hasattr(session.config, "workerinput"):  # a pytest-xdist worker: the controller writes
        return
    payload = state.collector.payload(collect.environment(seed=state.seed, cwd=session.config.rootpath))
    for section in collect.SECTIONS:  # the outcome of the test that made each record
        for entry in payload[section]:
            if entry.get("test") in state.outcomes:
                entry["test_outcome"] = state.outcomes[entry["test"]]
    _mark_falsifying(payload["checks"], state.falsifying)
    try:
        state.written = collect.write_results(state.report_dir / "results.json", payload)
    except OSError as e:  # a full disk, a quota, a read-only or unwritable folder: one line, no traceback
        from eqcheck.util.full_disk import storage_error

        full = storage_error(e, state.report_dir / "results.json")
        state.problem = f"results.json not written: {full if full is not None else e}"
        return
    try:
        from eqcheck import report
    except ModuleNotFoundError as e:
        if e.name in ("eqcheck.report",):
            return  # no HTML report installed: skip quietly
        if e.name in ("jinja2", "matplotlib", "markupsafe"):
            # eqcheck's core install has no HTML report: results.json is written, the page is not.
            state.problem = (f"results.json written; the HTML report needs {e.name}, which is not "
                             "installed (pip install 'eqcheck[report]')")
            return
        state.problem = f"importing eqcheck.report failed: {type(e).__name__}: {e}"
        return
    render = getattr(report, "render", None)
    if render is None:
        return
    try:
        state.html = render(payload, state.report_dir)
    except OSError as e:  # e.g. the disk filled up between the JSON and the page
        state.problem = f"results.json written; index.html not written: {e}"
    except Exception as e:  # noqa: BLE001 - the JSON is written; say what went wrong with the HTML
        state.problem = f"eqcheck.report.render failed: {type(e).__name__}: {e}"


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    mutation = config.stash.get(_MUTATION, None)
    line = mutation.summary() if mutation is not None else None
    if line:
        terminalreporter.write_line(line)
    state = config.stash.get(_STATE, None)
    if state is not None and state.written is None and state.problem:
        terminalreporter.write_line(f"eqcheck: {state.problem}", red=True)
    if state is None or state.written is None:
        return
    counts = state.collector.counts()
    expected = {}
    for c in state.collector.checks:
        if c.get("expected") is not None and c.get("expected") == c.get("status") and c["status"] != "passed":
            expected[c["status"]] = expected.get(c["status"], 0) + 1
    tally = ", ".join(
        f"{n} {s}" + (f" ({expected[s]} expected)" if s in expected else "") for s, n in sorted(counts.items())
    ) or "no checks"
    extra = []
    for section in ("traces", "lie", "curves"):
        n = len(state.collector.sections[section])
        if n:
            extra.append(f"{n} {section}")
    tests = len({c.get("test") or f"#{i}" for i, c in enumerate(state.collector.checks)})
    line = f"eqcheck: {sum(counts.values())} checks in {tests} test{'' if tests == 1 else 's'} ({tally})"
    if extra:
        line += ", " + ", ".join(extra)
    terminalreporter.write_line(f"{line} -> {state.written}")
    if state.html is not None:
        terminalreporter.write_line(f"eqcheck: report -> {state.html}")
    if state.problem:
        terminalreporter.write_line(f"eqcheck: {state.problem}", red=True)
