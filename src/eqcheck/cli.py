"""The ``eqcheck`` command line.

``eqcheck report --results reports/results.json --out reports/`` renders the HTML
equivariance-error report (one self-contained ``index.html``) from the results JSON that the
eqcheck pytest plugin writes. ``--screenshot FILE.png`` also opens the page in headless Chromium
and saves a screenshot
(Playwright driving the system Chromium).

Exit status: 0 on success, 2 when the results file is missing or does not follow the schema
(the message says which key is wrong and how to fix it), 3 when Chromium fails.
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
    return parser


def _report(args: argparse.Namespace) -> int:
    from eqcheck.errors import EqcheckError
    from eqcheck.report import load_results, render

    try:
        path = render(load_results(args.results), args.out)
    except EqcheckError as exc:
        print(f"eqcheck report: {exc}", file=sys.stderr)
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
    parser.error(f"unknown command {args.command!r}")  # exits with status 2
    return 2


if __name__ == "__main__":
    sys.exit(main())
