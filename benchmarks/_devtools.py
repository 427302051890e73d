"""A headless Chromium driven through the Chrome DevTools protocol, over a pipe, stdlib only.

Chromium started with ``--remote-debugging-pipe`` reads protocol commands on its file descriptor
3 and writes replies and events on 4, each message one JSON object ended by a NUL byte: no port,
no WebSocket, nothing another process on the machine can reach, and no package beyond Python's.
:class:`Chromium` is the browser (one process, a throwaway profile); :class:`Page` one tab
attached to it, which records the console's errors and warnings, uncaught exceptions and the
browser's own error log, and keeps the page offline: a request that leaves the loopback gets an
empty answer (the Rerun viewer asks Google for a web font, rerun.io for its examples and for
telemetry), so the page loads the same with or without a network, sends nothing out, and no
failed request counts as an error.

Chromium: Debian's ``chromium`` (``apt-get install -y chromium``), or the browser named by
``IKSERVO_CHROMIUM``. Software rendering (SwiftShader's WebGL) needs no GPU and no display.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.parse
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

Message = dict[str, Any]
BROWSERS = ("chromium", "chromium-browser", "google-chrome")
LOOPBACK = ("127.0.0.1", "localhost", "::1")
_CONSOLE = ("error", "assert", "warning")  # the console calls kept (debug, log, info are not)
# Python's subprocess passes descriptors under their own numbers, and dash's `3<&N` takes one
# digit: a few lines of Python move the pipe's ends to the browser's fds 3 and 4, then exec it.
_AS_FDS_3_AND_4 = """import fcntl, os, sys
ends = [fcntl.fcntl(int(fd), fcntl.F_DUPFD, 10) for fd in sys.argv[1:3]]
for fd in sys.argv[1:3]:
    os.close(int(fd))
for number, fd in zip((3, 4), ends):
    os.dup2(fd, number)
    os.close(fd)
os.execv(sys.argv[3], sys.argv[3:])"""


class DevToolsError(RuntimeError):
    """The browser failed, refused a command or did not answer in time."""


def find_chromium() -> str | None:
    """The browser to drive: ``$IKSERVO_CHROMIUM``, else the first of :data:`BROWSERS` on PATH."""
    named = os.environ.get("IKSERVO_CHROMIUM")
    if named:
        return shutil.which(named)
    return next((path for name in BROWSERS if (path := shutil.which(name))), None)


class Chromium:
    """A headless Chromium and its DevTools pipe.

    Args:
        executable: the browser (see :func:`find_chromium`).
        timeout: how long a command may take [s] before :class:`DevToolsError`.
    """

    def __init__(self, executable: str, timeout: float = 60.0) -> None:
        """Start the browser with a throwaway profile."""
        self.timeout = timeout
        self.profile = tempfile.mkdtemp(prefix="ikservo-chromium-")
        commands_r, self._commands = os.pipe()  # we write, Chromium reads on its fd 3
        self._replies, replies_w = os.pipe()  # Chromium writes on its fd 4, we read
        args = [
            executable, "--headless", "--remote-debugging-pipe", f"--user-data-dir={self.profile}",
            "--no-sandbox",  # as root (CI), Chromium refuses to start sandboxed
            "--use-angle=swiftshader", "--enable-unsafe-swiftshader",  # WebGL on the CPU
            "--disable-dev-shm-usage", "--no-first-run", "--no-default-browser-check",
            "--disable-background-networking", "--disable-extensions", "--mute-audio",
            "about:blank",
        ]  # fmt: skip
        self.log = Path(self.profile) / "chromium.log"
        with self.log.open("wb") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-c", _AS_FDS_3_AND_4, str(commands_r), str(replies_w), *args],
                pass_fds=(commands_r, replies_w),
                stdin=subprocess.DEVNULL, stdout=log, stderr=log,
            )  # fmt: skip
        os.close(commands_r)
        os.close(replies_w)
        self._buffer = b""
        self._next_id = 0
        self._listeners: dict[str, Callable[[Message], None]] = {}
        try:
            self.version: str = self.call("Browser.getVersion")["product"]
        except BaseException:
            self.close()
            raise

    def send(self, method: str, params: Message | None = None, session: str | None = None) -> int:
        """Send a command without waiting for its reply; return its id."""
        self._next_id += 1
        message: Message = {"id": self._next_id, "method": method, "params": params or {}}
        if session is not None:
            message["sessionId"] = session
        data = json.dumps(message).encode() + b"\0"
        try:
            while data:
                data = data[os.write(self._commands, data) :]
        except OSError:
            raise DevToolsError(f"{method}: {self._gone()}") from None
        return self._next_id

    def call(
        self, method: str, params: Message | None = None, session: str | None = None,
        timeout: float | None = None,
    ) -> Message:  # fmt: skip
        """Send a command and return its result, handing events to their listeners meanwhile.

        Raises:
            DevToolsError: the browser's error for the command, a timeout, or a browser gone.
        """
        wanted = self.send(method, params, session)
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while True:
            message = self._receive(deadline, method)
            if message.get("id") == wanted:
                if "error" in message:
                    raise DevToolsError(f"{method}: {message['error'].get('message')}")
                result: Message = message.get("result", {})
                return result
            self._dispatch(message)

    def pump(self, seconds: float) -> None:
        """Hand every event that comes in the next ``seconds`` [s] to its listener."""
        deadline = time.monotonic() + seconds
        while True:
            try:
                self._dispatch(self._receive(deadline, None))
            except TimeoutError:
                return

    def listen(self, session: str, listener: Callable[[Message], None]) -> None:
        """Call ``listener`` with every event of ``session`` (a page's)."""
        self._listeners[session] = listener

    def _dispatch(self, message: Message) -> None:
        if "method" in message and (listener := self._listeners.get(message.get("sessionId", ""))):
            listener(message)

    def _receive(self, deadline: float, method: str | None) -> Message:
        """The next message; TimeoutError at ``deadline`` when pumping, else DevToolsError."""
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                if method is None:
                    raise TimeoutError
                raise DevToolsError(f"{method}: no reply from the browser in time")
            ready, _, _ = select.select([self._replies], [], [], left)
            if ready:
                chunk = os.read(self._replies, 1 << 20)
                if not chunk:
                    raise DevToolsError(f"{method or 'events'}: {self._gone()}")
                self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        parsed: Message = json.loads(message)
        return parsed

    def _gone(self) -> str:
        """Why the pipe closed: the browser's exit status and the last line it logged."""
        try:
            code = self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            code = None
        lines = self.log.read_text(errors="replace").strip().splitlines() or ["nothing logged"]
        return f"the browser has gone (exit status {code}): {lines[-1][:300]}"

    def close(self) -> None:
        """Quit the browser (killed after 10 s) and delete its profile."""
        if self.process.poll() is None:
            try:
                self.send("Browser.close")
                self.process.wait(timeout=10)
            except (DevToolsError, subprocess.TimeoutExpired):
                self.process.kill()
                self.process.wait()
        for fd in (self._commands, self._replies):
            with contextlib.suppress(OSError):
                os.close(fd)
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> Chromium:
        """Use as a context: the browser quits on leaving it."""
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Quit the browser."""
        self.close()


class Page:
    """A tab of ``browser`` with a viewport of ``width`` × ``height`` CSS pixels, kept offline.

    Attributes:
        errors: the console's errors, uncaught exceptions and the browser's error log, a line each.
        warnings: the console's warnings and the browser's warning log, a line each.
        offline: the URLs off the loopback that were answered empty.
    """

    def __init__(self, browser: Chromium, width: int, height: int) -> None:
        """Open the tab and start recording its console."""
        self.browser = browser
        target = browser.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.session: str = browser.call(
            "Target.attachToTarget", {"targetId": target, "flatten": True}
        )["sessionId"]
        self.errors: list[str] = []
        self.warnings: list[str] = []
        self.offline: list[str] = []
        browser.listen(self.session, self._on_event)
        for domain in ("Page", "Runtime", "Log"):
            self.call(f"{domain}.enable")
        self.call("Fetch.enable", {"patterns": [{"urlPattern": "*"}]})
        # Rerun's viewer logs at debug level through console.debug (tens of thousands of lines
        # while it compiles its shaders): dropped in the page, so they never cross the pipe.
        self.call("Page.addScriptToEvaluateOnNewDocument", {"source": "console.debug = () => {};"})
        self.call(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
        )

    def call(
        self, method: str, params: Message | None = None, timeout: float | None = None
    ) -> Message:
        """A command to this tab (see :meth:`Chromium.call`)."""
        return self.browser.call(method, params, self.session, timeout)

    def navigate(self, url: str) -> None:
        """Go to ``url`` (returns when the browser has started loading it)."""
        if error := self.call("Page.navigate", {"url": url}).get("errorText"):
            raise DevToolsError(f"{url}: {error}")

    def evaluate(self, expression: str, timeout: float | None = None) -> Any:
        """The value of a JavaScript expression in the page (a promise is awaited).

        Raises:
            DevToolsError: the exception it threw, as the page describes it.
        """
        reply = self.call(
            "Runtime.evaluate",
            {"expression": expression, "returnByValue": True, "awaitPromise": True},
            timeout,
        )
        if details := reply.get("exceptionDetails"):
            thrown = details.get("exception", {})
            why = thrown.get("description") or thrown.get("value") or details.get("text")
            raise DevToolsError(f"{expression[:60]}: {why}")
        return reply["result"].get("value")

    def screenshot(self) -> bytes:
        """The viewport as a PNG file's bytes."""
        data: str = self.call("Page.captureScreenshot", {"format": "png"})["data"]
        return base64.b64decode(data)

    def _on_event(self, event: Message) -> None:
        method, params = event["method"], event.get("params", {})
        if method == "Fetch.requestPaused":
            self._answer(params)
        elif method == "Runtime.consoleAPICalled" and params["type"] in _CONSOLE:
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in params["args"])
            (self.warnings if params["type"] == "warning" else self.errors).append(text.strip())
        elif method == "Runtime.exceptionThrown":
            details = params["exceptionDetails"]
            thrown = details.get("exception", {}).get("description") or details.get("text")
            self.errors.append(f"uncaught: {thrown}")
        elif method == "Log.entryAdded" and params["entry"]["level"] in ("error", "warning"):
            entry = params["entry"]
            line = f"{entry['text']} ({entry['url']})" if entry.get("url") else entry["text"]
            (self.errors if entry["level"] == "error" else self.warnings).append(line)

    def _answer(self, request: Message) -> None:
        """Let a request to the loopback through; answer any other one empty (200, no body)."""
        url = request["request"]["url"]
        if urllib.parse.urlsplit(url).hostname in LOOPBACK or url.startswith("data:"):
            go_on = {"requestId": request["requestId"]}
            self.browser.send("Fetch.continueRequest", go_on, self.session)
            return
        self.offline.append(url)
        cors = [{"name": "Access-Control-Allow-Origin", "value": "*"}]
        self.browser.send(
            "Fetch.fulfillRequest",
            {"requestId": request["requestId"], "responseCode": 200, "responseHeaders": cors},
            self.session,
        )
