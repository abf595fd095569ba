"""The ``eqcheck`` command line.

``eqcheck report --results reports/results.json --out reports/`` renders the HTML
equivariance-error report (one self-contained ``index.html``) from the results JSON that the
eqcheck pytest plugin writes. ``--screenshot FILE.png`` also opens the page in headless Chromium
and saves a screenshot
(Playwright driving the system Chromium).

Exit status: 0 on success, 2 for what the user can fix: a results file that is missing,
unreadable, not JSON, nested too deeply or not following the schema (the message says which key
is wrong and how to fix it), a missing extra (``pip install 'eqcheck[report]'``), an output folder
that cannot be written, a full disk or quota, a read-only file system; 3 when Chromium fails.
Each is one line on stderr, and no file is left half-written (every file is written atomically; an
output folder the command created is removed again when nothing was written into it).

One error boundary (:func:`main`, :func:`report_error`), as eqhand's command line: any other
exception is a bug, one ``internal error`` line and exit status 1 (``EQCHECK_DEBUG=1`` shows the
traceback); Ctrl-C exits 130.

``eqcheck mutate --target Encoder [--target ...] [--kinds a,b] [--dtype float64] -- properties/``
runs the test selection after ``--`` against every equivariance mutant that applies to the
targets (:mod:`eqcheck.mutants`; one pytest subprocess per mutant and dtype, with a progress bar),
prints the mutation score and the survivors, and writes ``reports/mutants.json`` atomically after
every run (a second call resumes). Exit status: 0 when every mutant was killed, 1 when some
survived or errored, 2 on bad arguments or when the unmutated selection fails.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

__all__ = ["main", "build_parser", "report_error", "EXTRAS"]

#: The optional packages a command needs, and the extra of the eqcheck distribution that installs them.
EXTRAS = {"jinja2": "report", "markupsafe": "report", "matplotlib": "report", "PIL": "report",
          "playwright": "browser"}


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
    from eqcheck.report import load_results, render

    results = load_results(args.results)  # before anything is created: a bad file writes nothing
    created = _missing_ancestor(args.out)
    try:
        path = render(results, args.out)
    except BaseException:
        _remove_if_empty(created, args.out)
        raise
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
        atomic_write_bytes(args.screenshot, png)  # creates the folder; a full disk leaves no part
        print(f"eqcheck report: wrote {args.screenshot} ({len(png) / 1024:.0f} KiB)")
        for line in console_errors:
            print(f"eqcheck report: console error in the page: {line}", file=sys.stderr)
    return 0


def _missing_ancestor(path: Path) -> Path | None:
    """The outermost folder of ``path`` that does not exist yet (what a ``mkdir -p`` would create)."""
    top = None
    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        top, p = p, p.parent
    return top


def _remove_if_empty(top: Path | None, path: Path) -> None:
    """Remove the folders from ``path`` up to ``top`` that a failed command created and left empty."""
    if top is None:
        return
    p = Path(os.path.abspath(path))
    while True:
        try:
            p.rmdir()  # only an empty folder goes
        except OSError:
            return
        if p == top:
            return
        p = p.parent


def report_error(prog: str, exc: BaseException, debug: bool = False) -> int:
    """The error boundary: print one line for ``exc`` on stderr and return the exit status (2: the
    user's to fix, 1: a bug). Re-raises a bug under ``debug``."""
    from eqcheck.errors import EqcheckError
    from eqcheck.util.full_disk import storage_error

    def say(text: str) -> None:
        print(f"{prog}: " + " | ".join(ln.strip() for ln in str(text).splitlines() if ln.strip()), file=sys.stderr)

    if isinstance(exc, EqcheckError):
        say(str(exc))
        return 2
    if isinstance(exc, ModuleNotFoundError) and (exc.name or "").split(".")[0] in EXTRAS:
        name = exc.name.split(".")[0]
        say(f"this command needs {name}, which is not installed; install eqcheck's "
            f"{EXTRAS[name]!r} extra: pip install 'eqcheck[{EXTRAS[name]}]'")
        return 2
    full = storage_error(exc)  # a full disk, a quota, a read-only file system: device, file, space
    if full is not None:
        say(str(full))
        return 2
    if isinstance(exc, OSError) and exc.filename is not None:  # a path the user gave or must fix
        where = exc.filename if exc.filename2 is None else f"{exc.filename} -> {exc.filename2}"
        say(f"cannot use {where}: {exc.strerror or type(exc).__name__}; check the path and its permissions, "
            "or choose another one")
        return 2
    if debug:
        raise exc
    text = " | ".join(ln.strip() for ln in str(exc).splitlines() if ln.strip())[:300] or "(no message)"
    say(f"internal error (a bug, please report it with the command line): {type(exc).__name__}: {text}; "
        "rerun with EQCHECK_DEBUG=1 for the traceback")
    return 1


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``eqcheck`` console script; returns the exit status (0 ok, 1 bug, 2 the
    user's to fix, 3 Chromium failed, 130 interrupted)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    commands = {"report": _report, "mutate": _mutate}
    if args.command not in commands:
        parser.error(f"unknown command {args.command!r}")  # exits with status 2
    prog = f"eqcheck {args.command}"
    try:
        return commands[args.command](args)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; every file is written atomically, so none is left half-written",
              file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the boundary: every exception ends in one line and a status
        return report_error(prog, exc, debug=bool(os.environ.get("EQCHECK_DEBUG")))


if __name__ == "__main__":
    sys.exit(main())
