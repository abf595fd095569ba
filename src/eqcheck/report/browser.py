"""Open a report in headless Chromium and record what a reader's browser would see.

Chromium is driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``: commands
on fd 3, replies on fd 4, NUL-terminated JSON), so no port is opened, no websocket library is
needed and no browser is downloaded: only the standard library and Debian's ``chromium``.

:func:`inspect_page` loads one HTML file and returns a :class:`PageReport`: console errors,
uncaught exceptions, JavaScript dialogs, every network request other than the page itself and
``data:`` URIs, the figures (present, visible, image decoded, caption), the summary table, the
page text and a PNG screenshot. It measures only; tests decide what passes.

>>> with Chromium() as browser:                                        # doctest: +SKIP
...     report = inspect_page("reports/index.html", browser)
...     assert not report.console_errors and not report.external_requests
"""

from __future__ import annotations

import fcntl
import json
import os
import queue
import shutil
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from eqcheck.errors import EqcheckError

__all__ = ["BrowserError", "Chromium", "PageReport", "find_chromium", "inspect_page", "CHROMIUM_FLAGS"]

#: Flags from ../shared/ENVIRONMENT.md, plus what keeps a headless run quiet and repeatable.
CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--no-first-run", "--no-default-browser-check",
    "--disable-extensions", "--disable-sync", "--metrics-recording-only", "--mute-audio",
    "--hide-scrollbars", "--force-color-profile=srgb", "--remote-debugging-pipe",
)


class BrowserError(EqcheckError, RuntimeError):
    """Chromium could not be started or did not answer (the message has its stderr tail)."""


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


class Chromium:
    """A headless Chromium process and its DevTools pipe. Use as a context manager."""

    def __init__(self, executable: str | None = None, timeout: float = 30.0):
        self.executable = executable or find_chromium()
        if not self.executable:
            raise BrowserError(
                "Chromium not found: expected `chromium` on PATH or /usr/bin/chromium (or set "
                "$CHROMIUM). Install it with `bash scripts/ensure-chromium.sh` (Debian package "
                "chromium)."
            )
        self.timeout = timeout
        self._next_id = 0
        self._replies: dict[int, dict] = {}
        self._events: "queue.Queue[dict]" = queue.Queue()
        self._sessions: dict[str, list[dict]] = {}
        self._proc: subprocess.Popen | None = None

    # -- process ----------------------------------------------------------------------------

    def __enter__(self) -> "Chromium":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> None:
        self._profile = tempfile.TemporaryDirectory(prefix="eqcheck-chromium-")
        self._stderr = open(Path(self._profile.name) / "stderr.log", "w+b")
        cmd_r, self._cmd_w = os.pipe()   # we write commands; Chromium reads them on fd 3
        self._out_r, out_w = os.pipe()   # Chromium writes replies on fd 4; we read them
        # Move the child's ends above fd 9 so that placing them on 3 and 4 cannot clobber them.
        hi_r, hi_w = fcntl.fcntl(cmd_r, fcntl.F_DUPFD_CLOEXEC, 10), fcntl.fcntl(out_w, fcntl.F_DUPFD_CLOEXEC, 10)
        os.close(cmd_r)
        os.close(out_w)
        argv = [self.executable, *CHROMIUM_FLAGS, f"--user-data-dir={self._profile.name}/profile",
                "about:blank"]
        bash = shutil.which("bash") or "/bin/bash"
        # bash puts the pipe ends on fds 3 and 4, then execs Chromium (no preexec_fn: safe with threads).
        wrapper = f'exec "$@" 3<&{hi_r} 4>&{hi_w} {hi_r}<&- {hi_w}>&-'
        try:
            self._proc = subprocess.Popen([bash, "-c", wrapper, "chromium", *argv],
                                          stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                          stderr=self._stderr, pass_fds=(hi_r, hi_w))
        finally:
            os.close(hi_r)
            os.close(hi_w)
        self._reader = threading.Thread(target=self._read_loop, name="chromium-devtools", daemon=True)
        self._reader.start()
        self.send("Target.setDiscoverTargets", {"discover": False})

    def close(self) -> None:
        if self._proc is None:
            return
        try:
            if self._proc.poll() is None:
                try:
                    self.send("Browser.close", timeout=5)
                except BrowserError:
                    pass
                try:
                    self._proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    self._proc.kill()  # the process this object started, by its handle
                    self._proc.wait(timeout=5)
        finally:
            for fd in (self._cmd_w, self._out_r):
                try:
                    os.close(fd)
                except OSError:
                    pass
            self._stderr.close()
            self._profile.cleanup()
            self._proc = None

    def stderr_tail(self, n: int = 1500) -> str:
        try:
            self._stderr.flush()
            self._stderr.seek(0)
            return self._stderr.read().decode("utf-8", "replace")[-n:]
        except (OSError, ValueError):
            return ""

    # -- protocol ---------------------------------------------------------------------------

    def _read_loop(self) -> None:
        buf = b""
        while True:
            try:
                chunk = os.read(self._out_r, 1 << 20)
            except OSError:
                break
            if not chunk:
                break
            buf += chunk
            *messages, buf = buf.split(b"\0")
            for raw in messages:
                self._events.put(json.loads(raw))
        self._events.put({"method": "_closed"})

    def send(self, method: str, params: dict | None = None, session: str | None = None,
             timeout: float | None = None) -> dict:
        """Send one command and return its ``result`` (raises :class:`BrowserError` on an error reply)."""
        self._next_id += 1
        mid = self._next_id
        msg: dict[str, Any] = {"id": mid, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        try:
            os.write(self._cmd_w, json.dumps(msg).encode() + b"\0")
        except OSError as exc:
            raise BrowserError(f"Chromium's DevTools pipe is closed ({exc}); stderr: {self.stderr_tail()}") from None
        reply = self._wait(lambda: self._replies.pop(mid, None), f"the reply to {method}", timeout)
        if "error" in reply:
            raise BrowserError(f"{method} failed: {reply['error']}")
        return reply.get("result", {})

    def _wait(self, ready, what: str, timeout: float | None):
        """Pump messages, in the order Chromium sent them, until ``ready()`` returns a value."""
        deadline = time.monotonic() + (timeout or self.timeout)
        while True:
            self._drain()
            value = ready()
            if value is not None:
                return value
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError(f"timed out after {timeout or self.timeout:g} s waiting for {what}; "
                                   f"Chromium stderr: {self.stderr_tail()}")
            try:
                self._dispatch(self._events.get(timeout=min(left, 0.1)))
            except queue.Empty:
                continue

    def _drain(self) -> None:
        while True:
            try:
                self._dispatch(self._events.get_nowait())
            except queue.Empty:
                return

    def _dispatch(self, msg: dict) -> None:
        if msg.get("method") == "_closed":
            self._events.put(msg)  # keep the marker for later waits
            raise BrowserError(f"Chromium exited (exit status {self._proc.poll() if self._proc else '?'}); "
                               f"stderr: {self.stderr_tail()}")
        if "id" in msg:
            self._replies[msg["id"]] = msg
            return
        sid = msg.get("sessionId")
        if sid in self._sessions and "method" in msg:
            self._sessions[sid].append(msg)
            if msg["method"] == "Page.javascriptDialogOpening":
                # Answer at once, or the page blocks. Sent without waiting for the reply.
                self._next_id += 1
                os.write(self._cmd_w, json.dumps({"id": self._next_id, "sessionId": sid,
                                                  "method": "Page.handleJavaScriptDialog",
                                                  "params": {"accept": False}}).encode() + b"\0")

    def wait_event(self, session: str, method: str, timeout: float | None = None) -> dict:
        events = self._sessions[session]

        def ready():
            return next((e for e in events if e["method"] == method), None)

        return self._wait(ready, f"the event {method}", timeout)

    def open_session(self, width: int, height: int) -> tuple[str, str]:
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        self._sessions[session] = []
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.send(f"{domain}.enable", session=session)
        self.send("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
                  session=session)
        return target, session

    def events(self, session: str) -> list[dict]:
        self._drain()
        return list(self._sessions.get(session, []))

    def close_target(self, target: str, session: str) -> None:
        self.send("Target.closeTarget", {"targetId": target})
        self._sessions.pop(session, None)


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
    load_seconds: float = 0.0

    @property
    def figures(self) -> list[dict]:
        return self.dom.get("figures", [])

    @property
    def text(self) -> str:
        return self.dom.get("text", "")


_DOM_PROBE = r"""
(() => {
  const visible = el => {
    if (!el) return false;
    const r = el.getBoundingClientRect(), s = getComputedStyle(el);
    return r.width > 0 && r.height > 0 && s.display !== 'none' && s.visibility !== 'hidden'
      && parseFloat(s.opacity) > 0;
  };
  const figures = [...document.querySelectorAll('figure')].map(f => {
    const img = f.querySelector('img'), cap = f.querySelector('figcaption');
    return {id: f.id, visible: visible(f), has_img: !!img, img_visible: visible(img),
            img_decoded: !!img && img.complete && img.naturalWidth > 0 && img.naturalHeight > 0,
            natural_size: img ? [img.naturalWidth, img.naturalHeight] : null,
            img_scheme: img ? (img.getAttribute('src') || '').split(':')[0] : null,
            caption: cap ? cap.innerText.trim() : '', caption_visible: visible(cap)};
  });
  const summary = document.querySelector('#summary-table');
  return {
    title: document.title, ready_state: document.readyState, figures,
    declared_figures: document.body ? Number(document.body.dataset.figures) : null,
    summary_visible: visible(summary),
    summary_rows: summary && summary.tBodies.length ? summary.tBodies[0].rows.length : 0,
    summary_cell_classes: summary ? [...summary.querySelectorAll('td.cell')].map(td => td.className) : [],
    scripts: document.scripts.length,
    images: [...document.images].map(i => (i.getAttribute('src') || '').slice(0, 40)),
    injected: document.querySelectorAll('img[onerror], img[src="x"], [onload]').length,
    text: document.body ? document.body.innerText : '',
    page_height: document.documentElement.scrollHeight,
  };
})()
"""


def _remote_text(obj: dict) -> str:
    if "value" in obj:
        return str(obj["value"])
    return obj.get("description") or obj.get("unserializableValue") or obj.get("type", "")


def inspect_page(html_path: str | Path, browser: Chromium, width: int = 1280, height: int = 900,
                 full_page: bool = False, settle: float = 0.3) -> PageReport:
    """Load ``html_path`` in ``browser`` and report console, network, DOM and a screenshot."""
    path = Path(html_path).resolve()
    if not path.is_file():
        raise BrowserError(f"no HTML file at {str(path)!r}: render the report first "
                           "(eqcheck report --results RESULTS.json --out DIR)")
    url = path.as_uri()
    target, session = browser.open_session(width, height)
    try:
        t0 = time.monotonic()
        nav = browser.send("Page.navigate", {"url": url}, session=session)
        if nav.get("errorText"):
            raise BrowserError(f"Chromium could not open {url}: {nav['errorText']}")
        browser.wait_event(session, "Page.loadEventFired")
        # Let late console messages and requests arrive, then wait for every image to decode.
        time.sleep(settle)
        browser.send("Runtime.evaluate", {"expression": "Promise.all([...document.images].map("
                                          "i => i.decode().catch(() => null))).then(() => 1)",
                                          "awaitPromise": True}, session=session)
        load_seconds = time.monotonic() - t0
        dom = browser.send("Runtime.evaluate", {"expression": _DOM_PROBE, "returnByValue": True},
                           session=session)
        if "exceptionDetails" in dom:
            raise BrowserError(f"the DOM probe failed: {dom['exceptionDetails']}")
        params: dict[str, Any] = {"format": "png"}
        if full_page:
            metrics = browser.send("Page.getLayoutMetrics", session=session)["cssContentSize"]
            params.update(captureBeyondViewport=True,
                          clip={"x": 0, "y": 0, "width": width, "height": metrics["height"], "scale": 1})
        import base64

        shot = base64.b64decode(browser.send("Page.captureScreenshot", params, session=session)["data"])
        report = PageReport(url=url, dom=dom["result"]["value"], screenshot=shot, load_seconds=load_seconds)
        for ev in browser.events(session):
            m, p = ev["method"], ev.get("params", {})
            if m == "Runtime.consoleAPICalled":
                text = " ".join(_remote_text(a) for a in p.get("args", []))
                if p.get("type") in ("error", "assert"):
                    report.console_errors.append(f"console.{p['type']}: {text}")
                elif p.get("type") == "warning":
                    report.console_warnings.append(text)
            elif m == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                report.console_errors.append("uncaught exception: " + (
                    d.get("exception", {}).get("description") or d.get("text", "")))
            elif m == "Log.entryAdded":
                e = p.get("entry", {})
                line = f"{e.get('source')}: {e.get('text')}" + (f" ({e['url']})" if e.get("url") else "")
                if e.get("level") == "error":
                    report.console_errors.append(line)
                elif e.get("level") == "warning":
                    report.console_warnings.append(line)
            elif m == "Page.javascriptDialogOpening":
                report.dialogs.append(f"{p.get('type')}: {p.get('message')}")
            elif m == "Network.requestWillBeSent":
                req = p.get("request", {}).get("url", "")
                report.requests.append(req)
                if not (req == url or req.startswith("data:") or req == "about:blank"):
                    report.external_requests.append(req)
        return report
    finally:
        browser.close_target(target, session)
