"""Ctrl-C ends any command within a second with exit 130, one line and no traceback.

Each case runs the console entry point in a subprocess and sends SIGINT once the command is
busy: in Python code (the handler's path), in a compiled kernel that releases the GIL and never
returns to Python (the watchdog's path), and in a real run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests import REPO

# A command module registered on the fly: `busy python` sleeps in Python, `busy kernel` spins in
# a compiled loop that holds no GIL and never checks for signals, as the project's kernels do.
BUSY = """
import sys, time
import numba
from ikservo.sim.cli import main as cli

@numba.njit(nogil=True, cache=False)
def spin(n):
    x = 0.0
    for i in range(n):
        x += (i % 7) * 1e-9
    return x

def run(args):
    spin(10)  # compile first
    print("busy", flush=True)
    if args.where == "python":
        time.sleep(60)
    else:
        spin(10**12)
    return 0

def add(sub):
    p = sub.add_parser("busy")
    p.add_argument("where", choices=["python", "kernel"])
    p.set_defaults(func=run)

sys.modules["busy_command"] = sys.modules[__name__]
cli.COMMANDS.append("busy_command:add")
sys.exit(cli.main())
"""


def _interrupt(
    argv: list[str], ready: str | None, delay: float, cwd: Path
) -> tuple[int, str, float]:
    """Start a command, wait for ``ready`` on stdout (or ``delay`` s), SIGINT it; return the
    exit code, stderr and the seconds from the signal to the exit."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd, env=env
    )
    assert proc.stdout is not None
    if ready is not None:
        assert proc.stdout.readline().strip() == ready
        time.sleep(0.2)
    else:
        time.sleep(delay)
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    return proc.returncode, err, time.perf_counter() - sent


@pytest.mark.parametrize("where", ["python", "kernel"])
def test_sigint_ends_a_busy_command_with_130_and_one_line(tmp_path: Path, where: str) -> None:
    argv = [sys.executable, "-c", BUSY, "busy", where]
    code, err, seconds = _interrupt(argv, "busy", 0.0, tmp_path)
    assert code == 130 and err == "ikservo: interrupted\n", err
    assert seconds < 3.0  # 0.5 s of grace plus the exit; generous for a loaded machine


def test_sigint_during_a_run_leaves_no_output_and_no_temporary_folder(tmp_path: Path) -> None:
    ikservo = Path(sys.executable).with_name("ikservo")
    argv = [str(ikservo), "run", "circle", "--set", "duration=300", "--out", str(tmp_path / "r")]
    code, err, _ = _interrupt(argv, None, 2.5, tmp_path)
    assert code == 130 and err == "ikservo: interrupted\n", err
    assert list(tmp_path.iterdir()) == []
    assert _recording_processes_in(tmp_path) == []  # the run's recording process ended too


def _recording_processes_in(cwd: Path) -> list[int]:
    """The pids of ``ikservo.sim.recording.serve`` processes working in ``cwd`` (Linux /proc)."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            here = (proc / "cwd").resolve() == cwd.resolve()
            serving = b"ikservo.sim.recording.serve" in (proc / "cmdline").read_bytes()
        except OSError:  # gone meanwhile, or not ours to read
            continue
        if here and serving:
            found.append(int(proc.name))
    return found
