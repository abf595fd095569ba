"""The ``eqcheck`` command line.

``eqcheck report --results reports/results.json --out reports/`` renders the HTML
equivariance-error report (one self-contained ``index.html``) from the results JSON that the
eqcheck pytest plugin writes. ``--screenshot FILE.png`` also opens the page in headless Chromium
and saves a screenshot
(Playwright driving the system Chromium).

Exit status: 0 on success, 2 when the results file is missing or does not follow the schema
(the message says which key is wrong and how to fix it), 3 when Chromium fails.

``eqcheck mutate --target Encoder [--target ...] [--kinds a,b] [--dtype float64] -- properties/``
runs the test selection after ``--`` against every equivariance mutant that applies to the
targets (:mod:`eqcheck.mutants`; one pytest subprocess per mutant and dtype, with a progress bar),
prints the mutation score and the survivors, and writes ``reports/mutants.json`` atomically after
every run (a second call resumes). Exit status: 0 when every mutant was killed, 1 when some
survived or errored, 2 on bad arguments or when the unmutated selection fails.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="eqcheck",
        description="eqcheck: prove or refute the equivariance of a network. Subcommands work on "
        "the results JSON (eqcheck.results/1) that the eqcheck pytest plugin writes.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    rep = sub.add_parser(
        "report",
        help="render the HTML equivariance-error report from a results JSON",
        description="Render one self-contained HTML page (figures embedded, no network request) "
        "from the results JSON. Sections that the results lack are shown as absent.",
    )
    rep.add_argument("--results", required=True, type=Path, metavar="RESULTS.json",
                     help="the results JSON written by the eqcheck pytest plugin "
                     "(`make verify` writes reports/results.json)")
    rep.add_argument("--out", required=True, type=Path, metavar="DIR",
                     help="folder to write index.html into (created if missing)")
    rep.add_argument("--screenshot", type=Path, metavar="FILE.png", default=None,
                     help="also open the page in headless Chromium and save a PNG screenshot")
    rep.add_argument("--width", type=int, default=1280, help="screenshot width in CSS pixels (default 1280)")
    rep.add_argument("--height", type=int, default=1800,
                     help="screenshot height in CSS pixels (default 1800; ignored with --full-page)")
    rep.add_argument("--full-page", action="store_true", help="screenshot the whole page, not the first screen")
    _add_mutate(sub)
    return parser


def _add_mutate(sub: argparse._SubParsersAction) -> None:
    mut = sub.add_parser(
        "mutate",
        help="run a test selection against equivariance mutants of the target modules",
        description="Mutation testing for equivariance tests: each mutant breaks one module's declared "
        "law at some group elements (eqcheck.mutants.kinds); the selection should fail with each installed. "
        "Usage: eqcheck mutate --target Encoder -- properties/",
    )
    mut.add_argument("--target", action="append", required=True, metavar="TARGET[=LABEL][@FIRST,...]",
                     help="module class (or Class:submodule.path) to mutate; LABEL names it in the score; "
                     "FIRST lists test paths run first for its mutants (repeatable)")
    mut.add_argument("--kinds", default=None, metavar="KIND,KIND", help="only these mutant kinds (default: all that apply)")
    mut.add_argument("--dtype", action="append", choices=("float32", "float64"), default=None,
                     help="dtype of the checks (repeatable; default float32)")
    mut.add_argument("--out", type=Path, default=Path("reports/mutants.json"), metavar="FILE",
                     help="the JSON record (default reports/mutants.json), rewritten after every run")
    mut.add_argument("--fresh", action="store_true", help="ignore an earlier record instead of resuming it")
    mut.add_argument("--jobs", type=int, default=1, help="pytest subprocesses at a time (default 1)")
    mut.add_argument("--timeout", type=float, default=600.0, help="seconds per pytest run (default 600)")
    mut.add_argument("--no-progress", action="store_true", help="no progress bar")
    mut.add_argument("selection", nargs="*", metavar="PYTEST_ARGS", help="after --: the test selection")


def _mutate(args: argparse.Namespace) -> int:
    from eqcheck.mutants.runner import MutationRunError, parse_plan, run_mutation

    try:
        plans = [parse_plan(t) for t in args.target]
        kinds = [k for k in args.kinds.split(",") if k] if args.kinds else None
        if kinds:
            from eqcheck.mutants import kind_named

            for k in kinds:
                kind_named(k)
        if args.jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
        record = run_mutation(plans, list(args.selection), dtypes=tuple(args.dtype or ["float32"]), kinds=kinds,
                              out=args.out, fresh=args.fresh, jobs=args.jobs, timeout=args.timeout,
                              progress=not args.no_progress)
    except (ValueError, MutationRunError) as exc:
        print(f"eqcheck mutate: {exc}", file=sys.stderr)
        return 2
    print(f"eqcheck mutate: wrote {args.out}")
    bad = [r for r in record["runs"] if r["status"] in ("survived", "error")]
    return 1 if bad else 0


def _report(args: argparse.Namespace) -> int:
    from eqcheck.errors import EqcheckError
    from eqcheck.report import load_results, render

    try:
        path = render(load_results(args.results), args.out)
    except EqcheckError as exc:
        print(f"eqcheck report: {exc}", file=sys.stderr)
        return 2
    except UnicodeDecodeError:  # a binary file: not JSON at all
        print(f"eqcheck report: {args.results} is not a results JSON (not UTF-8 text); pass the file the eqcheck "
              f"pytest plugin wrote (`make verify` writes reports/results.json)", file=sys.stderr)
        return 2
    print(f"eqcheck report: wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")
    if args.screenshot is not None:
        from eqcheck.report.page import atomic_write_bytes
        from eqcheck.report.screenshot import BrowserError, screenshot_page

        try:
            png, console_errors = screenshot_page(path, width=args.width, height=args.height,
                                                  full_page=args.full_page)
        except BrowserError as exc:
            print(f"eqcheck report: screenshot failed: {exc}", file=sys.stderr)
            return 3
        args.screenshot.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(args.screenshot, png)
        print(f"eqcheck report: wrote {args.screenshot} ({len(png) / 1024:.0f} KiB)")
        for line in console_errors:
            print(f"eqcheck report: console error in the page: {line}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``eqcheck`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "report":
        return _report(args)
    if args.command == "mutate":
        return _mutate(args)
    parser.error(f"unknown command {args.command!r}")  # exits with status 2
    return 2


if __name__ == "__main__":
    sys.exit(main())
