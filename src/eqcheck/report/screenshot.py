"""A report page in headless Chromium, through Playwright.

``eqcheck report --screenshot FILE.png`` opens the rendered page in the system's Chromium (Debian's
``chromium`` package; Playwright downloads no browser here: ``executable_path`` points at the
system one) and saves a PNG. The same launcher serves the report's browser tests.

Playwright is an optional dependency (the ``browser`` extra): it is imported inside
:func:`launch`, so ``import eqcheck.report`` works without it.

>>> png, errors = screenshot_page("reports/index.html")                # doctest: +SKIP
"""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from eqcheck.errors import EqcheckError

__all__ = ["BrowserError", "CHROMIUM_FLAGS", "find_chromium", "launch", "screenshot_page"]

#: Flags from ../shared/ENVIRONMENT.md: without the background-networking ones, Chromium tries to
#: reach Google's hosts at start (refused on a closed network, and a request the tests would see).
CHROMIUM_FLAGS = (
    "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
    "--no-first-run", "--no-default-browser-check", "--disable-extensions", "--disable-sync",
    "--disable-quic", "--metrics-recording-only", "--mute-audio", "--hide-scrollbars",
    "--force-color-profile=srgb",
)

_INSTALL = "install it with `bash scripts/ensure-chromium.sh` (Debian package chromium)"


class BrowserError(EqcheckError, RuntimeError):
    """Chromium or Playwright is missing, or the browser failed (the message says which)."""


def find_chromium() -> str | None:
    """Path of a Chromium executable: ``$CHROMIUM``, then ``chromium`` / ``chromium-browser`` on PATH."""
    env = os.environ.get("CHROMIUM")
    if env:
        return env if os.access(env, os.X_OK) else None
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None


@contextmanager
def launch(executable: str | None = None) -> Iterator[Any]:
    """A headless Playwright ``Browser`` on the system Chromium; closed on exit."""
    exe = executable or find_chromium()
    if not exe:
        raise BrowserError(f"Chromium not found: expected `chromium` on PATH or /usr/bin/chromium "
                           f"(or set $CHROMIUM); {_INSTALL}")
    try:
        # Optional dependency, imported here so that the report renders without it.
        from playwright.sync_api import Error as PlaywrightError
        from playwright.sync_api import sync_playwright
    except ModuleNotFoundError:
        raise BrowserError("Playwright is not installed: expected the `playwright` package "
                           "(pip install 'eqcheck[browser]' or `pip install playwright`; it drives the "
                           "system Chromium, no browser download)") from None
    with sync_playwright() as p:
        try:
            browser = p.chromium.launch(executable_path=exe, headless=True, args=list(CHROMIUM_FLAGS))
        except PlaywrightError as exc:
            raise BrowserError(f"Chromium at {exe} did not start: {str(exc).splitlines()[0]}; "
                               f"{_INSTALL}") from None
        try:
            yield browser
        finally:
            browser.close()


def screenshot_page(html_path: str | Path, width: int = 1280, height: int = 1800,
                    full_page: bool = False) -> tuple[bytes, list[str]]:
    """Open ``html_path`` and return (PNG bytes, the console errors the page printed)."""
    path = Path(html_path).resolve()
    if not path.is_file():
        raise BrowserError(f"no HTML file at {str(path)!r}: render the report first "
                           "(eqcheck report --results RESULTS.json --out DIR)")
    errors: list[str] = []
    with launch() as browser:
        page = browser.new_page(viewport={"width": width, "height": height})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(f"uncaught exception: {e}"))
        page.goto(path.as_uri(), wait_until="load")
        page.evaluate("Promise.all([...document.images].map(i => i.decode().catch(() => null)))")
        png = page.screenshot(full_page=full_page)
    return png, errors
