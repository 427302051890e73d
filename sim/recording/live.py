"""Live viewers: checking a gRPC URL, and spawning a local viewer where there is a display."""

from __future__ import annotations

import os
import socket
import sys
import urllib.parse
from pathlib import Path

import rerun as rr

from ikservo.models.errors import IkservoError
from ikservo.sim.recording.layout import APPLICATION_ID

LIVE_TIMEOUT = 5.0  # [s] to wait for a live viewer before going on without it
DEFAULT_GRPC_PORT = 9876  # Rerun's


def url_error(url: str) -> str | None:
    """What is wrong with a viewer's gRPC URL (``rerun+http://host:port/proxy``), or None."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme not in ("rerun", "rerun+http", "rerun+https") or parts.hostname is None:
        return "not a Rerun gRPC URL such as rerun+http://127.0.0.1:9876/proxy"
    return None


def unreachable(url: str, timeout: float = 1.0) -> str | None:
    """Why no viewer listens at a gRPC URL, or None when something does."""
    if why := url_error(url):
        return why
    parts = urllib.parse.urlsplit(url)
    address = (str(parts.hostname), parts.port or DEFAULT_GRPC_PORT)
    try:
        with socket.create_connection(address, timeout=timeout):
            return None
    except OSError as exc:
        return f"nothing listens at {address[0]}:{address[1]} ({exc.strerror or exc})"


class NoViewerError(IkservoError):
    """A live viewer could not be started or reached (the run goes on without it)."""


def spawn_viewer() -> str:
    """Start a local viewer, this environment's ``rerun`` first; return its gRPC URL.

    ``.venv/bin/ikservo run --spawn`` so works without an activated venv. Where no viewer can
    open a window (Linux without a display), or the one started does not listen, it raises
    :class:`NoViewerError` before any gRPC sink exists: such a sink waits 5 s more on closing.
    """
    linux = sys.platform.startswith("linux")
    if linux and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise NoViewerError("no display here (DISPLAY, WAYLAND_DISPLAY); try --connect instead")
    beside = Path(sys.executable).with_name("rerun")
    executable = str(beside) if beside.is_file() else None
    enabled = rr.RecordingStream(APPLICATION_ID)  # else rr.spawn logs that rerun is disabled
    rr.spawn(port=DEFAULT_GRPC_PORT, connect=False, executable_path=executable, recording=enabled)
    url = f"rerun+http://127.0.0.1:{DEFAULT_GRPC_PORT}/proxy"
    if why := unreachable(url):
        raise NoViewerError(f"the viewer it started does not listen: {why}")
    return url
