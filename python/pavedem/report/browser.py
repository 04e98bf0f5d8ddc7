"""Open a page in headless Chromium and report what a reader's browser would see.

The browser is driven over the Chrome DevTools protocol on a pipe (``--remote-debugging-pipe``: commands on
file descriptor 3, replies and events on 4, each message JSON terminated by a NUL byte), so no Python
package beyond the standard library is needed. :func:`check_page` loads a ``file://`` URL, waits for its
load event, then reads every ``<img>``'s ``complete`` / ``naturalWidth``, collects console errors, uncaught
exceptions and failed loads, and takes a full-page PNG screenshot.

Chromium is Debian's ``chromium`` package (``apt-get install -y chromium``); :func:`find_chromium` looks for
``$PAVEDEM_CHROMIUM``, then ``chromium``, ``chromium-browser``, ``google-chrome`` on ``PATH``.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["BrowserError", "PageCheck", "find_chromium", "check_page", "INSTALL_HINT"]

INSTALL_HINT = (
    "install Chromium: `apt-get update && apt-get install -y chromium` (Debian/Ubuntu), "
    "or set PAVEDEM_CHROMIUM to a Chromium/Chrome executable"
)

_CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


class BrowserError(RuntimeError):
    """Chromium is missing, did not start, or did not answer in time."""


@dataclass
class PageCheck:
    """What the browser saw of one page.

    Attributes
    ----------
    images : list of dict
        One per ``<img>``: ``src`` (first 60 characters), ``complete``, ``naturalWidth``, ``naturalHeight``.
    errors : list of str
        Console errors, uncaught exceptions, log entries of level error and failed network loads.
    title : str
        The document title.
    text_length : int
        Characters of visible text (``document.body.innerText``).
    scroll_height : int
        Height of the laid-out page [CSS px].
    screenshot : Path or None
        The full-page PNG, when asked for.
    """

    images: list[dict[str, Any]] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    title: str = ""
    text_length: int = 0
    scroll_height: int = 0
    screenshot: Path | None = None

    @property
    def broken_images(self) -> list[dict[str, Any]]:
        """Images that did not load (not complete or zero natural width)."""
        return [im for im in self.images if not im["complete"] or im["naturalWidth"] <= 0]


def find_chromium() -> str | None:
    """Path of a Chromium executable, or None."""
    env = os.environ.get("PAVEDEM_CHROMIUM")
    if env:
        return env if Path(env).is_file() else shutil.which(env)
    for name in _CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


class _Pipe:
    """A DevTools session over the two pipes of one Chromium process."""

    def __init__(self, proc: subprocess.Popen, to_browser: int, from_browser: int) -> None:
        self.proc, self.wfd, self.rfd = proc, to_browser, from_browser
        self.buf = b""
        self.next_id = 0
        self.events: list[dict[str, Any]] = []

    def send(
        self, method: str, params: dict | None = None, session: str | None = None, timeout: float = 30.0
    ) -> dict[str, Any]:
        self.next_id += 1
        msg: dict[str, Any] = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        data = json.dumps(msg).encode() + b"\0"
        while data:
            n = os.write(self.wfd, data)
            data = data[n:]
        want = self.next_id
        deadline = time.monotonic() + timeout
        while True:
            m = self._read(deadline, f"the reply to {method}")
            if m.get("id") == want:
                if "error" in m:
                    raise BrowserError(f"chromium: {method} failed: {m['error'].get('message', m['error'])}")
                return m.get("result", {})
            self.events.append(m)

    def wait_event(self, method: str, timeout: float = 30.0) -> dict[str, Any]:
        for i, m in enumerate(self.events):
            if m.get("method") == method:
                return self.events.pop(i)
        deadline = time.monotonic() + timeout
        while True:
            m = self._read(deadline, f"the event {method}")
            if m.get("method") == method:
                return m
            self.events.append(m)

    def _read(self, deadline: float, what: str) -> dict[str, Any]:
        while b"\0" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError(f"chromium: no answer within the time limit while waiting for {what}")
            ready, _, _ = select.select([self.rfd], [], [], left)
            if not ready:
                continue
            chunk = os.read(self.rfd, 1 << 20)
            if not chunk:
                raise BrowserError(f"chromium exited (code {self.proc.poll()}) while waiting for {what}")
            self.buf += chunk
        raw, self.buf = self.buf.split(b"\0", 1)
        return json.loads(raw)


_IMAGES_JS = """JSON.stringify({
  images: Array.from(document.images).map(im => ({src: im.getAttribute('src').slice(0, 60),
    complete: im.complete, naturalWidth: im.naturalWidth, naturalHeight: im.naturalHeight})),
  title: document.title,
  text: document.body ? document.body.innerText.length : 0,
  height: document.documentElement.scrollHeight})"""


def _event_errors(events: list[dict[str, Any]]) -> list[str]:
    out = []
    for m in events:
        method, p = m.get("method"), m.get("params", {})
        if method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.append("console: " + " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
        elif method == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            out.append("exception: " + str(d.get("exception", {}).get("description", d.get("text", ""))))
        elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            e = p["entry"]
            out.append(f"log ({e.get('source')}): {e.get('text')} {e.get('url', '')}".rstrip())
        elif method == "Network.loadingFailed" and not p.get("canceled"):
            out.append(f"load failed: {p.get('errorText')} (request {p.get('requestId')})")
    return out


def check_page(
    url: str,
    screenshot: Path | None = None,
    width: int = 1280,
    timeout: float = 60.0,
    chromium: str | None = None,
) -> PageCheck:
    """Load ``url`` in headless Chromium and return what it saw (see :class:`PageCheck`).

    Parameters
    ----------
    url : str
        A ``file://`` (or any) URL.
    screenshot : Path, optional
        Where to write a full-page PNG screenshot.
    width : int
        Viewport width [CSS px].
    timeout : float
        Seconds to wait for the browser at each step.
    chromium : str, optional
        The executable (default: :func:`find_chromium`).

    Raises
    ------
    BrowserError
        When no Chromium is found (with :data:`INSTALL_HINT`), it does not start or does not answer.
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise BrowserError(f"no Chromium found on PATH; {INSTALL_HINT}")
    profile = tempfile.mkdtemp(prefix="pavedem-chromium-")
    to_r, to_w = os.pipe()  # we write commands -> chromium reads fd 3
    from_r, from_w = os.pipe()  # chromium writes fd 4 -> we read
    args = [
        exe,
        "--headless",
        "--remote-debugging-pipe",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-first-run",
        "--no-default-browser-check",
        "--disable-extensions",
        "--disable-background-networking",
        "--disable-sync",
        "--mute-audio",
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
        f"--window-size={width},900",
        "about:blank",
    ]

    def _child_fds() -> None:
        # move both ends above 4 first, so that neither dup2 overwrites the other
        a = fcntl.fcntl(to_r, fcntl.F_DUPFD, 10)
        b = fcntl.fcntl(from_w, fcntl.F_DUPFD, 10)
        os.dup2(a, 3)  # dup2 clears close-on-exec: chromium inherits 3 and 4
        os.dup2(b, 4)

    try:
        proc = subprocess.Popen(
            args,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            close_fds=False,
            preexec_fn=_child_fds,
        )
    except OSError as exc:
        shutil.rmtree(profile, ignore_errors=True)
        raise BrowserError(f"{exe}: could not start ({exc}); {INSTALL_HINT}") from None
    os.close(to_r)
    os.close(from_w)
    pipe = _Pipe(proc, to_w, from_r)
    try:
        target = pipe.send("Target.createTarget", {"url": "about:blank"}, timeout=timeout)["targetId"]
        session = pipe.send("Target.attachToTarget", {"targetId": target, "flatten": True}, timeout=timeout)[
            "sessionId"
        ]
        for domain in ("Page", "Runtime", "Log", "Network"):
            pipe.send(f"{domain}.enable", session=session, timeout=timeout)
        pipe.send(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": 900, "deviceScaleFactor": 1, "mobile": False},
            session=session,
        )
        pipe.events.clear()
        pipe.send("Page.navigate", {"url": url}, session=session, timeout=timeout)
        pipe.wait_event("Page.loadEventFired", timeout=timeout)
        res = pipe.send(
            "Runtime.evaluate", {"expression": _IMAGES_JS, "returnByValue": True}, session=session, timeout=timeout
        )
        info = json.loads(res["result"]["value"])
        check = PageCheck(
            images=info["images"], title=info["title"], text_length=info["text"], scroll_height=info["height"]
        )
        if screenshot is not None:
            shot = pipe.send(
                "Page.captureScreenshot",
                {
                    "format": "png",
                    "captureBeyondViewport": True,
                    "clip": {"x": 0, "y": 0, "width": width, "height": max(1, check.scroll_height), "scale": 1},
                },
                session=session,
                timeout=timeout,
            )
            screenshot = Path(screenshot)
            screenshot.parent.mkdir(parents=True, exist_ok=True)
            screenshot.write_bytes(base64.b64decode(shot["data"]))
            check.screenshot = screenshot
        # events that arrived while evaluating are part of the page's life too
        check.errors = [e for e in _event_errors(pipe.events)]
        try:
            pipe.send("Browser.close", timeout=5)
        except BrowserError:
            pass
        return check
    finally:
        os.close(to_w)
        os.close(from_r)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)
