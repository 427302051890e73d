"""Recording in a second process, started before planning, so that its start-up costs no wait.

Importing Rerun and making a process's first recording cost a command about 0.3 s, more than
planning, running and measuring the shipped circle together. ``ikservo run`` therefore starts
:mod:`sim.recording.serve` first (:meth:`BackgroundRecorder.start`): it imports Rerun on the
other core, at the lowest priority, while this process plans and runs. After the loop the run
goes to it in one message (:meth:`BackgroundRecorder.open`: a pickle of 6.6 MB for the circle,
about 14 ms through the pipe), it sends the bulk to the files while this process computes the
metrics, and
:meth:`BackgroundRecorder.finish` sends those (2.3 MB) and waits until the files are complete:
for the circle, 65-80 ms of recording in all, against 0.36-0.39 s in-process. This module does
not import Rerun.

It pays where it is started about a second before the loop ends, as ``ikservo run`` starts it
(with the process). Started right before a short run in a warm process, it makes the recording
wait for its imports instead.

If the process cannot start, or ends without an answer, the caller records in-process instead
(:meth:`open` and :meth:`finish` return False): the files are the same either way. So does a
run above :data:`MAX_BYTES`, and one streamed to a live viewer (its warnings belong to this
process). An error the recording process raises (a full disk, a refused path) is raised here,
as it would be in-process.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import subprocess
import sys
from pathlib import Path
from types import TracebackType
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:  # not imported: this module is imported before anything heavy
    from sim.loop import RunData
    from sim.metrics import EETrack

MAX_BYTES = 256 * 2**20  # a larger run is recorded in-process: no second copy of it in memory
PIPE_BYTES = 2**20  # Linux's pipe-max-size for unprivileged processes, by default
# -P: the working folder is not put on sys.path (a "rerun.py" there would shadow rerun). The
# collector is off while the process imports (see sim.cli._collector_off), and then frozen. It
# runs at the lowest priority (nice 19): it needs 0.5 s of CPU before the loop ends, and on a
# loaded machine it would take it from this process (the recording added 21% to the median
# circle at nice 0, 14% at nice 19, 30 alternated rounds). An import that fails ends it quietly:
# the run is then recorded in-process, where the same import fails in the user's view if the
# fault is real.
_COMMAND = (
    sys.executable, "-P", "-c",
    "import gc, os\n"
    "gc.disable()\n"
    "os.nice(19)\n"
    "try:\n"
    "    from sim.recording.serve import main\n"
    "except BaseException:\n"
    "    raise SystemExit(3) from None\n"
    "raise SystemExit(main())\n",
)  # fmt: skip


def serves(files: bool, connect: str | None, spawn: bool) -> bool:
    """Whether a run asks for what the process writes: files, and no live viewer.

    A live viewer's warnings (unreachable, gone away) belong to the user's process.
    """
    return files and connect is None and not spawn


def run_bytes(data: RunData) -> int:
    """The bytes of the per-tick arrays of ``data`` [B] (pickled with its plan: about twice)."""
    per_tick = (data.q, data.qd, *data.servo, *data.gains)
    return sum(a.size * a.itemsize for a in per_tick) + data.q_des.nbytes + data.qd_des.nbytes


def _widen(pipe: IO[bytes] | None) -> None:
    """Give the run's pipe 1 MB where the system allows it (Linux: 64 kB by default).

    The circle's hand-over (6.6 MB) then takes 14 ms instead of 22 ms: fewer turns between the
    two processes.
    """
    try:
        import fcntl

        fcntl.fcntl(pipe.fileno(), fcntl.F_SETPIPE_SZ, PIPE_BYTES)  # type: ignore[union-attr]
    except (ImportError, AttributeError, OSError):  # not Linux, or a lower pipe-max-size
        pass


class BackgroundRecorder:
    """The recording process of one run (see the module docstring)."""

    def __init__(self, process: subprocess.Popen[bytes]) -> None:
        """Take a started :mod:`sim.recording.serve` process."""
        self.process = process

    @classmethod
    def start(cls) -> BackgroundRecorder | None:
        """Start the recording process; None if it cannot be started (record in-process)."""
        root = str(Path(__file__).resolve().parents[1])  # this code, installed or not
        path = os.environ.get("PYTHONPATH")
        env = {
            **os.environ,
            "PYTHONPATH": root if not path else root + os.pathsep + path,
            "IKSERVO_JIT": "0",  # it runs no kernel: numba is not imported (0.15 s of CPU)
            "MUJOCO_GL": "disable",  # nor does it render: no OpenGL loaded (0.05 s)
            "OPENBLAS_NUM_THREADS": "1",  # nor does it need threads to compete with this process
        }
        try:
            process = subprocess.Popen(
                _COMMAND, stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env,
                start_new_session=True,  # Ctrl-C reaches this process alone, which ends it
            )  # fmt: skip
        except OSError:
            return None
        _widen(process.stdin)
        return cls(process)

    def open(
        self, data: RunData, scenario_toml: str, paths: list[Path | None], recording_ids: list[str]
    ) -> bool:
        """Hand over the run; False (and the process ended) if it is gone or the run too large.

        On False the caller records in-process.
        """
        message = ("open", data, scenario_toml, paths, recording_ids)
        if run_bytes(data) <= MAX_BYTES and self._send(message):
            return True
        self.close()
        return False

    def finish(self, ee: EETrack, metrics: list[dict[str, Any]]) -> bool:
        """Send the metrics and wait until the files are complete; False if the process is gone.

        Raises:
            Exception: what the recording process raised (an OSError for a full disk, ...).
        """
        sent = self._send(("finish", ee, metrics))
        stdout: IO[bytes] | None = self.process.stdout
        try:
            kind, value = pickle.load(stdout) if stdout is not None else ("gone", None)
        except Exception:  # no answer, or one this process cannot read: record here instead
            kind, value = "gone", None
        self.close()
        if kind == "failed":
            raise value if isinstance(value, BaseException) else RuntimeError(str(value))
        return sent and kind == "done"

    def _send(self, message: tuple[Any, ...]) -> bool:
        """Write one message; False if the process has ended or the message could not be sent.

        A message cut short is dropped by the process, which then owes no answer.
        """
        stdin = self.process.stdin
        if stdin is None or self.process.poll() is not None:
            return False
        try:
            pickle.dump(message, stdin, protocol=pickle.HIGHEST_PROTOCOL)
            stdin.flush()
        except Exception:  # a broken pipe (it ended: finish() reads why, if it said), or pickling
            return False
        return True

    def close(self) -> None:
        """End the process (it has answered, or its unfinished files are the caller's to drop)."""
        for pipe in (self.process.stdin, self.process.stdout):
            if pipe is not None:
                with contextlib.suppress(OSError):  # unflushed bytes to a reader that is gone
                    pipe.close()
        if self.process.returncode is None:
            self.process.kill()
            self.process.wait()

    def __enter__(self) -> BackgroundRecorder:
        """Use as a context: the process is ended on leaving it."""
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """End the process."""
        self.close()
