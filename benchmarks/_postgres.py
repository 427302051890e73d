"""A throwaway PostgreSQL server on a loopback port, for the distributed-tuning tests and figures.

Debian's ``postgresql`` package (``.ci/run`` installs it) puts ``initdb`` and ``pg_ctl`` in
``/usr/lib/postgresql/VERSION/bin``, not always on PATH. PostgreSQL refuses to run as root: as
root, the server runs as ``nobody``. ``fsync=off``: the data are thrown away.
"""

from __future__ import annotations

import os
import pwd
import shutil
import socket
import subprocess
import tempfile
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

PG_BINS = sorted(Path("/usr/lib/postgresql").glob("*/bin"))


def free_port() -> int:
    """A loopback TCP port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def installed() -> bool:
    """Whether ``initdb`` is found (on PATH or in Debian's folder)."""
    return Path(_tool("initdb")).exists()


def _tool(name: str) -> str:
    return shutil.which(name) or str((PG_BINS[-1] if PG_BINS else Path("/nonexistent")) / name)


@contextmanager
def throwaway_server() -> Iterator[str]:
    """Start a server in a new temporary folder; yield its URL (database ``postgres``).

    Raises:
        FileNotFoundError: PostgreSQL is not installed.
    """
    if not installed():
        raise FileNotFoundError("PostgreSQL is not installed (apt-get install postgresql)")
    folder = Path(tempfile.mkdtemp(prefix="ikservo-pg-"))  # not under pytest's 0700 root folder
    data = folder / "data"
    prefix: list[str] = []
    if os.geteuid() == 0:
        nobody = pwd.getpwnam("nobody")
        os.chown(folder, nobody.pw_uid, nobody.pw_gid)
        prefix = ["runuser", "-u", "nobody", "--"]
    port = free_port()
    init = [*prefix, _tool("initdb"), "-D", str(data), "-U", "postgres", "--auth=trust"]
    subprocess.run(init, check=True, capture_output=True, cwd=folder)
    options = f"-k {folder} -p {port} -c listen_addresses=127.0.0.1 -c fsync=off"
    pg_ctl = [*prefix, _tool("pg_ctl"), "-D", str(data)]
    start = [*pg_ctl, "-o", options, "-w", "start", "-l", str(folder / "log")]
    subprocess.run(start, check=True, capture_output=True, cwd=folder)
    try:
        yield f"postgresql+psycopg://postgres@127.0.0.1:{port}/postgres"
    finally:
        subprocess.run([*pg_ctl, "-m", "immediate", "stop"], capture_output=True, cwd=folder)
        shutil.rmtree(folder, ignore_errors=True)


def new_database(server: str) -> str:
    """Create an empty database on the server (a URL ending in ``/postgres``); its URL."""
    import psycopg

    name = "fresh_" + uuid.uuid4().hex[:12]
    with psycopg.connect(server.replace("+psycopg", ""), autocommit=True) as connection:
        connection.execute(f"CREATE DATABASE {name}")
    return server.rsplit("/", 1)[0] + "/" + name
