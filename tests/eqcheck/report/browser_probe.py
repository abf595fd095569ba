"""Test support: what a reader's browser sees of a report page, measured through Playwright.

:func:`inspect_page` loads one HTML file in the system Chromium (launched by
:func:`eqcheck.report.screenshot.launch`) and returns a :class:`PageReport`: console errors,
uncaught exceptions, JavaScript dialogs, every network request other than the page itself and
``data:`` URIs, the figures (present, visible, image decoded, caption), the summary table, the
sections present, each test row (open or folded, its counterexample and folded examples visible or
not), the page text and a PNG screenshot. It measures only; the tests decide what passes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from eqcheck.report.screenshot import BrowserError

__all__ = ["PageReport", "inspect_page"]


@dataclass
class PageReport:
    """What the browser saw of one page (measurements only)."""

    url: str
    console_errors: list[str] = field(default_factory=list)
    console_warnings: list[str] = field(default_factory=list)
    dialogs: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    external_requests: list[str] = field(default_factory=list)
    dom: dict = field(default_factory=dict)
    screenshot: bytes = b""

    @property
    def figures(self) -> list[dict]:
        return self.dom.get("figures", [])

    @property
    def text(self) -> str:
        return self.dom.get("text", "")


_DOM_PROBE = r"""
() => {
  const visible = el => {
    if (!el) return false;
    const r = el.getBoundingClientRect(), s = getComputedStyle(el);
    // checkVisibility: false inside a closed <details> too (its content is content-visibility: hidden,
    // which still gives the boxes a size)
    return r.width > 0 && r.height > 0 && s.display !== 'none' && s.visibility !== 'hidden'
      && parseFloat(s.opacity) > 0 && (!el.checkVisibility || el.checkVisibility());
  };
  const figures = [...document.querySelectorAll('figure')].map(f => {
    const img = f.querySelector('img'), cap = f.querySelector('figcaption');
    return {id: f.id, visible: visible(f), has_img: !!img, img_visible: visible(img),
            img_decoded: !!img && img.complete && img.naturalWidth > 0 && img.naturalHeight > 0,
            natural_size: img ? [img.naturalWidth, img.naturalHeight] : null,
            img_scheme: img ? (img.getAttribute('src') || '').split(':')[0] : null,
            caption: cap ? cap.innerText.trim() : '', caption_visible: visible(cap),
            in_closed_details: !!f.closest('details:not([open])')};
  });
  const summary = document.querySelector('#summary-table');
  return {
    title: document.title, ready_state: document.readyState, figures,
    declared_figures: document.body ? Number(document.body.dataset.figures) : null,
    summary_visible: visible(summary),
    summary_text: summary ? summary.innerText : '',
    summary_rows: summary && summary.tBodies.length ? summary.tBodies[0].rows.length : 0,
    summary_cell_classes: summary ? [...summary.querySelectorAll('td.cell')].map(td => td.className) : [],
    scripts: document.scripts.length,
    images: [...document.images].map(i => (i.getAttribute('src') || '').slice(0, 40)),
    injected: document.querySelectorAll('img[onerror], img[src="x"], [onload]').length,
    text: document.body ? document.body.innerText : '',
    page_height: document.documentElement.scrollHeight,
    sections: [...document.querySelectorAll('main > section')].map(s => s.id),
    tests: [...document.querySelectorAll('details.test')].map(d => {
      const rows = [...d.querySelectorAll('table.examples tbody tr')];
      return {id: d.id, open: d.open, summary: d.querySelector('summary').innerText.trim(),
              counterexample_visible: visible(d.querySelector('p.counterexample')),
              falsifying_visible: visible(d.querySelector('pre.falsifying')),
              element_rows_visible: [...d.querySelectorAll('table.elements tbody tr')].filter(visible).length,
              folded_rows: rows.length, folded_rows_visible: rows.filter(visible).length};
    }),
  };
}
"""


def inspect_page(html_path: str | Path, browser: Any, width: int = 1280, height: int = 900,
                 full_page: bool = False, settle_ms: int = 300) -> PageReport:
    """Load ``html_path`` in a Playwright ``browser``; report console, network, DOM and a screenshot."""
    path = Path(html_path).resolve()
    if not path.is_file():
        raise BrowserError(f"no HTML file at {str(path)!r}: render the report first")
    report = PageReport(url=path.as_uri())

    def on_console(msg: Any) -> None:
        if msg.type in ("error", "assert"):
            report.console_errors.append(f"console.{msg.type}: {msg.text}")
        elif msg.type == "warning":
            report.console_warnings.append(msg.text)

    def on_dialog(dialog: Any) -> None:
        report.dialogs.append(f"{dialog.type}: {dialog.message}")
        dialog.dismiss()

    def on_request(req: Any) -> None:
        report.requests.append(req.url)
        if not (req.url == report.url or req.url.startswith("data:") or req.url == "about:blank"):
            report.external_requests.append(req.url)

    context = browser.new_context(viewport={"width": width, "height": height})
    try:
        page = context.new_page()
        page.on("console", on_console)
        page.on("pageerror", lambda exc: report.console_errors.append(f"uncaught exception: {exc}"))
        page.on("dialog", on_dialog)
        page.on("request", on_request)
        page.goto(report.url, wait_until="load")
        page.wait_for_timeout(settle_ms)  # late console messages and requests
        page.evaluate("Promise.all([...document.images].map(i => i.decode().catch(() => null)))")
        report.dom = page.evaluate(_DOM_PROBE)
        report.screenshot = page.screenshot(full_page=full_page)
    finally:
        context.close()
    return report
