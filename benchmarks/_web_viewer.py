"""Recordings in Rerun's web viewer: served by this venv's ``rerun``, opened in a headless Chromium.

:func:`serve` runs ``rerun --serve-web`` on the loopback (free ports, no other address): with
files it serves them, without any it is a live viewer's gRPC proxy that an SDK streams to.
:func:`open_viewer` loads the viewer's page in a :class:`~benchmarks._devtools.Page` and returns
once the viewer has started (the page keeps its handle as ``window._handle``), holds a recording
that has stopped growing, and draws the same picture twice in a row. :func:`active_store` reads
back what the viewer holds, its recording or its active blueprint, as an ``.rrd`` file
(``WebHandle.save_recording``/``save_blueprint``).

Under software rendering on 2 busy cores the viewer takes 10-25 s to start and about as long
again to take in and draw a recording of a few MB: the timeouts are generous.
"""

from __future__ import annotations

import base64
import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from benchmarks._devtools import DevToolsError, Page

RERUN = Path(sys.executable).with_name("rerun")  # the venv's: the version that wrote the files
PANELS = ("blueprint", "selection", "time")  # the panels a picture can collapse or hide
STILL = 2.0  # [s] a recording's size must hold still this long to count as whole
# What the viewer holds, as base64 in slices (a Uint8Array is no JSON; btoa takes a string).
_ENCODE = """(() => {{ const b = window._handle.{method}(); let s = "";
for (let i = 0; i < b.length; i += 0x8000) s += String.fromCharCode(...b.subarray(i, i + 0x8000));
return btoa(s); }})()"""
_SIZE = "(() => { try { return window._handle.save_recording().length } catch (e) { return 0 } })()"


@dataclass(frozen=True)
class Served:
    """A running ``rerun --serve-web``.

    Attributes:
        url: the web viewer's page, connected to the server's recordings, light theme.
        grpc: the gRPC proxy's URL (``rerun+http://127.0.0.1:PORT/proxy``) for an SDK to stream to.
    """

    url: str
    grpc: str


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def _wait_listening(port: int, process: subprocess.Popen[bytes], log: Path, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            lines = log.read_text(errors="replace").strip().splitlines() or ["no output"]
            raise DevToolsError(f"rerun --serve-web exited with {process.returncode}: {lines[-1]}")
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.5):
            return
        time.sleep(0.1)
    raise DevToolsError(f"rerun --serve-web: nothing listens on 127.0.0.1:{port} after {timeout} s")


@contextlib.contextmanager
def serve(*files: Path, timeout: float = 30.0) -> Iterator[Served]:
    """Serve ``files`` (none: a live viewer's proxy) in the web viewer until the context ends."""
    web, grpc = _free_port(), _free_port()
    with tempfile.TemporaryDirectory(prefix="ikservo-serve-") as folder:
        log = Path(folder) / "rerun.log"
        command = [str(RERUN), "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc),
                   "--web-viewer-port", str(web), *map(str, files)]  # fmt: skip
        with log.open("wb") as out:  # a session of its own: see stop()
            process = subprocess.Popen(
                command, stdin=subprocess.DEVNULL, stdout=out, stderr=out,
                env={**os.environ, "RUST_LOG": "warn"}, start_new_session=True,
            )  # fmt: skip
        try:
            _wait_listening(grpc, process, log, timeout)
            _wait_listening(web, process, log, timeout)
            proxy = f"rerun+http://127.0.0.1:{grpc}/proxy"
            query = urllib.parse.urlencode({"url": proxy, "theme": "light", "persist": "0"})
            yield Served(f"http://127.0.0.1:{web}/?{query}", proxy)
        finally:
            stop(process)


def stop(process: subprocess.Popen[bytes]) -> None:
    """End a ``rerun`` started in a session of its own, and what it started (killed after 10 s).

    The venv's ``rerun`` is a Python script that runs the binary as its child and does not pass
    a SIGTERM on: ending the script alone leaves the server running. Its process group (the
    session's, numbered as the script) holds both.
    """
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def open_viewer(page: Page, url: str, min_bytes: int, timeout: float = 300.0) -> float:
    """Load the viewer at ``url`` in ``page`` and wait until it shows a whole recording.

    Whole: the viewer's recording, encoded, holds at least ``min_bytes`` and has not grown for
    :data:`STILL` seconds (it takes in a served file in batches, with pauses), and two
    screenshots 1 s apart are the same.

    Args:
        page: a fresh page.
        url: the viewer's page (:attr:`Served.url`).
        min_bytes: a size the recording reaches only once it is all there [bytes] (half its
            file's size: the viewer's encoding differs a little from the file's).
        timeout: for all of it [s].

    Returns:
        The seconds it took.

    Raises:
        DevToolsError: the viewer panicked, or did not start, load or settle within ``timeout``.
    """
    start = time.monotonic()
    deadline = start + timeout
    page.navigate(url)
    size, since = -1, start
    while True:
        if page.evaluate("typeof window._handle === 'object'"):
            if page.evaluate("window._handle.has_panicked()"):
                why = page.evaluate("window._handle.panic_message()")
                raise DevToolsError(f"the viewer panicked: {why}")
            now = page.evaluate(_SIZE)
            if now != size or now < min_bytes:
                size, since = now, time.monotonic()
            elif time.monotonic() - since >= STILL:
                break
        if time.monotonic() > deadline:
            raise DevToolsError(
                f"the viewer: no whole recording after {timeout:.0f} s ({max(size, 0)} bytes of "
                f"at least {min_bytes}; errors: {page.errors[-1:] or 'none'})"
            )
        page.browser.pump(1.0)
    settle(page, max(deadline - time.monotonic(), 10.0))
    return time.monotonic() - start


def settle(page: Page, timeout: float = 60.0) -> bytes:
    """Wait until the page draws the same picture twice, 1 s apart; return that screenshot."""
    deadline = time.monotonic() + timeout
    before = page.screenshot()
    while True:
        page.browser.pump(1.0)
        now = page.screenshot()
        if now == before:
            return now
        if time.monotonic() > deadline:
            raise DevToolsError(f"the viewer: still drawing after {timeout:.0f} s")
        before = now


def set_panels(page: Page, **states: str) -> None:
    """Expand, collapse or hide the viewer's panels for a picture (``blueprint="hidden"``, ...).

    This overrides the blueprint's panel states in this page only; the recording is untouched.

    Raises:
        ValueError: a panel not in :data:`PANELS`.
    """
    for panel, state in states.items():
        if panel not in PANELS:
            raise ValueError(f"panel {panel!r}: one of {', '.join(PANELS)}")
        page.evaluate(f"window._handle.override_panel_state({panel!r}, {state!r})")


def active_store(page: Page, what: str, path: Path) -> Path:
    """Write what the viewer holds, its ``"recording"`` or active ``"blueprint"``, to ``path``.

    Raises:
        ValueError: ``what`` is neither.
    """
    if what not in ("recording", "blueprint"):
        raise ValueError(f"what {what!r}: 'recording' or 'blueprint'")
    data = page.evaluate(_ENCODE.format(method=f"save_{what}"), timeout=120)
    path.write_bytes(base64.b64decode(data))
    return path
