"""Headless Chromium over the DevTools protocol: load a report from disk with no network, read its DOM, use
its filters, take a screenshot.

Chromium runs with a fresh profile and its background networking off, and resolves no host name
(``--host-resolver-rules``), so a page that tried to fetch anything from the network would fail to, and
the requests it made are kept (``requests``, ``failed``) for the caller to check. The browser is Debian's
``chromium`` (``scripts/setup.sh`` installs it), or the one ``$OOD_BENCH_CHROMIUM`` names.
"""

from __future__ import annotations

import base64
import contextlib
import inspect
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from ..benchmark.errors import OodBenchError

CHROMIUM_ENV = "OOD_BENCH_CHROMIUM"
CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-dev-shm-usage", "--host-resolver-rules=MAP * ~NOTFOUND", "--hide-scrollbars", "--mute-audio",
    "--remote-debugging-port=0",
)
LOCAL_SCHEMES = ("file:", "data:", "about:", "blob:")


class BrowserError(OodBenchError):
    """No Chromium, or the page failed in it; one line."""


def find_chromium() -> str:
    """The Chromium executable: ``$OOD_BENCH_CHROMIUM``, else the first of ``CANDIDATES`` on the PATH."""
    named = os.environ.get(CHROMIUM_ENV)
    if named:
        if not shutil.which(named):
            raise BrowserError(f"${CHROMIUM_ENV}={named} is not an executable")
        return shutil.which(named)
    for name in CANDIDATES:
        if shutil.which(name):
            return shutil.which(name)
    raise BrowserError(f"no Chromium found; install Debian's `chromium` (scripts/setup.sh does) "
                       f"or set ${CHROMIUM_ENV}")


class HeadlessChromium:
    """One headless Chromium with one page, driven over the DevTools protocol (a context manager)."""

    def __init__(self, executable: str | None = None, width: int = 1280, height: int = 900, timeout: float = 30):
        self.executable = executable or find_chromium()
        self.width, self.height, self.timeout = width, height, timeout
        self.requests: list[str] = []  # every URL the page asked for
        self.failed: list[str] = []  # 'URL: reason' of every request that failed
        self.errors: list[str] = []  # uncaught exceptions and console errors of the page
        self._next_id = 0
        self._events: list[dict] = []
        self._urls: dict[str, str] = {}

    def __enter__(self) -> HeadlessChromium:
        from websockets.sync.client import connect

        self._stack = contextlib.ExitStack()
        self._profile = Path(tempfile.mkdtemp(prefix="ood-bench-chromium-"))
        self._log = open(self._profile / "chromium.log", "wb")
        self._process = subprocess.Popen(
            [self.executable, *FLAGS, f"--user-data-dir={self._profile / 'profile'}",
             f"--window-size={self.width},{self.height}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT)
        try:
            port, path = self._devtools_address()
            options = {"proxy": None} if "proxy" in inspect.signature(connect).parameters else {}  # websockets >= 15
            self._socket = self._stack.enter_context(
                connect(f"ws://127.0.0.1:{port}{path}", max_size=None, open_timeout=self.timeout, **options))
            target = self.call("Target.createTarget", url="about:blank", page=False)["targetId"]
            self._session = self.call("Target.attachToTarget", targetId=target, flatten=True, page=False)["sessionId"]
            for domain in ("Page", "Runtime", "Network"):
                self.call(f"{domain}.enable")
            self.call("Emulation.setDeviceMetricsOverride", width=self.width, height=self.height,
                      deviceScaleFactor=1, mobile=False)
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._stack.close()
        self._process.terminate()
        try:
            self._process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        self._log.close()
        shutil.rmtree(self._profile, ignore_errors=True)

    def _devtools_address(self) -> tuple[str, str]:
        active = self._profile / "profile" / "DevToolsActivePort"  # Chromium writes its port and path here
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            if self._process.poll() is not None:
                raise BrowserError(f"{self.executable} exited with status {self._process.returncode}: "
                                   f"{self._log_tail()}")
            lines = active.read_text().split() if active.is_file() else []
            if len(lines) >= 2:
                return lines[0], lines[1]
            time.sleep(0.05)
        raise BrowserError(f"{self.executable} did not open its DevTools port in {self.timeout:.0f} s")

    def _log_tail(self) -> str:
        self._log.flush()
        text = (self._profile / "chromium.log").read_text(errors="replace").strip().splitlines()
        return " ".join(text[-1:]) or "no output"

    # ------------------------------------------------------------------ protocol
    def call(self, method: str, page: bool = True, **params) -> dict:
        """Send a DevTools command (to the page's session unless ``page=False``); its result."""
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params}
        if page:
            message["sessionId"] = self._session
        self._socket.send(json.dumps(message))
        while True:
            reply = self._receive(self.timeout)
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise BrowserError(f"{method}: {reply['error'].get('message')}")
                return reply.get("result", {})

    def _receive(self, timeout: float) -> dict:
        try:
            message = json.loads(self._socket.recv(timeout=timeout))
        except TimeoutError:
            raise BrowserError(f"Chromium sent nothing for {timeout:.0f} s") from None
        if "method" in message:
            self._event(message)
        return message

    def _event(self, message: dict) -> None:
        method, params = message["method"], message.get("params", {})
        if method == "Network.requestWillBeSent":
            self.requests.append(params["request"]["url"])
            self._urls[params["requestId"]] = params["request"]["url"]
        elif method == "Network.loadingFailed" and not params.get("canceled"):
            self.failed.append(f"{self._urls.get(params['requestId'], '?')}: {params.get('errorText')}")
        elif method == "Runtime.exceptionThrown":
            details = params["exceptionDetails"]
            self.errors.append(details.get("exception", {}).get("description") or details.get("text", ""))
        elif method == "Runtime.consoleAPICalled" and params.get("type") == "error":
            self.errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in params["args"]))
        self._events.append(message)

    def wait_event(self, method: str, timeout: float | None = None) -> dict:
        """The next event ``method`` (events seen since the last wait included)."""
        deadline = time.monotonic() + (timeout or self.timeout)
        while True:
            for i, event in enumerate(self._events):
                if event["method"] == method:
                    del self._events[: i + 1]
                    return event.get("params", {})
            self._events.clear()
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError(f"no {method} in {timeout or self.timeout:.0f} s")
            self._receive(left)

    # ------------------------------------------------------------------ the page
    def open(self, url: str) -> None:
        """Load ``url`` and wait for its load event."""
        self._events.clear()
        result = self.call("Page.navigate", url=url)
        if result.get("errorText"):
            raise BrowserError(f"cannot open {url}: {result['errorText']}")
        self.wait_event("Page.loadEventFired")

    def evaluate(self, expression: str):
        """The value of a JavaScript expression in the page (promises awaited)."""
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            raise BrowserError(f"{expression[:60]}...: {details.get('exception', {}).get('description') or details}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float | None = None):
        """Poll a JavaScript expression until it is truthy; its value."""
        deadline = time.monotonic() + (timeout or self.timeout)
        while True:
            value = self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise BrowserError(f"still false after {timeout or self.timeout:.0f} s: {expression}")
            time.sleep(0.05)

    def screenshot(self, path: Path, full_page: bool = True, max_height: int | None = None) -> Path:
        """A PNG of the page (all of it, or down to ``max_height`` CSS pixels)."""
        size = self.call("Page.getLayoutMetrics")["cssContentSize"]
        height = size["height"] if full_page else self.height
        clip = dict(x=0, y=0, width=self.width, height=min(height, max_height or height), scale=1)
        data = self.call("Page.captureScreenshot", format="png", captureBeyondViewport=True, clip=clip)["data"]
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(base64.b64decode(data))
        return path

    def network_requests(self) -> list[str]:
        """The URLs the page asked for that are not on this machine (empty for a self-contained page)."""
        return [url for url in self.requests if not url.startswith(LOCAL_SCHEMES)]


def load_report(browser: HeadlessChromium, index: Path) -> None:
    """Open a report page from disk, load all of its images and wait for its script to be ready."""
    browser.open(Path(index).resolve().as_uri())
    browser.wait_for("document.body.dataset.ready === 'true'")
    browser.evaluate("document.querySelectorAll('img[loading=lazy]').forEach(i => { i.loading = 'eager'; })")
    browser.wait_for("Array.from(document.images).every(i => i.complete)")


def screenshot(index: Path, out: Path, width: int = 1280, max_height: int | None = None) -> Path:
    """A PNG of a report page, as headless Chromium shows it from disk."""
    with HeadlessChromium(width=width) as browser:
        load_report(browser, index)
        if browser.errors:
            raise BrowserError(f"the page raised: {browser.errors[0]}")
        return browser.screenshot(out, max_height=max_height)
