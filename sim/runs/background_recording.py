"""Recording in a second process, started before planning, so that its start-up costs no wait.

Importing Rerun and making a process's first recording cost a command about 0.3 s, more than
planning, running and measuring the shipped circle together. ``ikservo run`` therefore starts
:mod:`ikservo.sim.recording.serve` first (:meth:`BackgroundRecorder.start`): it imports Rerun on the
other core, at the lowest priority, while this process imports and plans. The run then goes to
it in three messages, each pickled here and written to its pipe by a thread while this process
goes on (:meth:`BackgroundRecorder._post`):

1. right after planning, the plan and the files' paths (:meth:`BackgroundRecorder.prepare`:
   3.4 MB for the circle): it opens the files and sends what the plan gives while this process
   runs the loop;
2. right after the loop, the run without its plan (:meth:`BackgroundRecorder.open`: 3.3 MB):
   it sends the bulk while this process computes the metrics;
3. the end-effector track and the metrics (:meth:`BackgroundRecorder.finish`), which then waits
   until the files are complete. Having answered, the process ends by itself: this one does not
   wait for it (its exit takes 5-8 ms).

This module does not import Rerun.

It pays where it is started about a second before the loop ends, as ``ikservo run`` starts it
(with the process). Started right before a short run in a warm process, it makes the recording
wait for its imports instead.

If the process cannot start, or ends without an answer, the caller records in-process instead
(:meth:`prepare`, :meth:`open` and :meth:`finish` return False): the files are the same either
way. So does a run above :data:`MAX_BYTES`, and one streamed to a live viewer (its warnings
belong to this process). An error the recording process raises (a full disk, a refused path) is
raised here, as it would be in-process.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import pickle
import subprocess
import sys
import threading
from pathlib import Path
from types import TracebackType
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:  # not imported: this module is imported before anything heavy
    from ikservo.sim.loop.planned import RunData
    from ikservo.sim.metrics.compute import EETrack
    from ikservo.sim.planning.plan import Plan

MAX_BYTES = 256 * 2**20  # a larger run is recorded in-process: no second copy of it in memory
PIPE_BYTES = 2**20  # Linux's pipe-max-size for unprivileged processes, by default
# -P: the working folder is not put on sys.path (a "rerun.py" there would shadow rerun). The
# collector is off while the process imports (see ikservo.sim.cli.main._collector_off), and then
# frozen. It runs at the lowest priority (nice 19): it needs 0.5 s of CPU before the loop ends, and
# on a loaded machine it would take it from this process (the recording added 21% to the median
# circle at nice 0, 14% at nice 19, 30 alternated rounds). An import that fails ends it quietly:
# the run is then recorded in-process, where the same import fails in the user's view if the
# fault is real.
_COMMAND = (
    sys.executable, "-P", "-c",
    "import gc, os\n"
    "gc.disable()\n"
    "os.nice(19)\n"
    "try:\n"
    "    from ikservo.sim.recording.serve import main\n"
    "except BaseException:\n"
    "    raise SystemExit(3) from None\n"
    "raise SystemExit(main())\n",
)  # fmt: skip


def serves(files: bool, connect: str | None, spawn: bool) -> bool:
    """Whether a run asks for what the process writes: files, and no live viewer.

    A live viewer's warnings (unreachable, gone away) belong to the user's process.
    """
    return files and connect is None and not spawn


def run_bytes(plan: Plan, nsim: int) -> int:
    """The bytes of the per-tick arrays of ``nsim`` simulations of ``plan`` [B].

    What the loop records, per simulation and tick: q, qd, the servo's terms
    (:class:`~ikservo.controllers.pid.ServoTerms`) and the gains
    (:class:`~ikservo.sim.loop.planned.GainTrace`), n values each, plus the setpoints q_des and
    qd_des shared by the simulations.
    """
    from ikservo.controllers.pid import ServoTerms
    from ikservo.sim.loop.planned import GainTrace  # imported by now: the plan is made

    per_simulation = 2 + len(ServoTerms._fields) + len(GainTrace._fields)
    values = plan.timeline.t_servo.size * plan.chain.n * (nsim * per_simulation + 2)
    return 8 * values  # float64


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


def _raise_failed(kind: str, value: Any) -> None:
    """Raise what the recording process raised, if its answer says it failed."""
    if kind == "failed":
        raise value if isinstance(value, BaseException) else RuntimeError(str(value))


class BackgroundRecorder:
    """The recording process of one run (see the module docstring)."""

    def __init__(self, process: subprocess.Popen[bytes]) -> None:
        """Take a started :mod:`ikservo.sim.recording.serve` process."""
        self.process = process
        self._posting: threading.Thread | None = None  # the thread writing the last message
        self._posted = True  # whether every message so far was written whole
        self.answered = False  # the files are complete, and the process ends by itself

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

    def prepare(
        self, plan: Plan, scenario_toml: str, paths: list[Path], recording_ids: list[str]
    ) -> bool:
        """Hand over the plan and the files, before the loop; False if they cannot go.

        They cannot when the process is gone or the run would be above :data:`MAX_BYTES`; the
        process is then ended, and the caller records in-process.
        """
        if run_bytes(plan, len(paths)) <= MAX_BYTES and self._post(
            ("prepare", plan, scenario_toml, paths, recording_ids)
        ):
            return True
        return self._give_up()

    def open(self, data: RunData) -> bool:
        """Hand over the run, after :meth:`prepare`; False (and the process ended) if it is gone.

        On False the caller records in-process.

        Raises:
            Exception: what the recording process raised before it ended.
        """
        fields = {f.name: getattr(data, f.name) for f in dataclasses.fields(data)}
        del fields["plan"]  # it went with prepare()
        return self._post(("open", fields)) or self._give_up()

    def finish(self, ee: EETrack, metrics: list[dict[str, Any]]) -> bool:
        """Send the metrics and wait until the files are complete; False if the process is gone.

        Raises:
            Exception: what the recording process raised (an OSError for a full disk, ...).
        """
        sent = self._post(("finish", ee, metrics)) and self._wait_posted()
        kind, value = self._answer()
        self.answered = kind == "done"
        self.close()
        _raise_failed(kind, value)
        return sent and self.answered

    def _give_up(self) -> bool:
        """End the process, and return False; raise what it raised if it ended having failed."""
        kind, value = self._answer() if self.process.poll() is not None else ("gone", None)
        self.close()
        _raise_failed(kind, value)
        return False

    def _answer(self) -> tuple[str, Any]:
        """The process's answer (it blocks until there is one); ``("gone", None)`` if none."""
        stdout: IO[bytes] | None = self.process.stdout
        try:
            kind, value = pickle.load(stdout) if stdout is not None else ("gone", None)
        except Exception:  # no answer, or one this process cannot read: record here instead
            return "gone", None
        return str(kind), value

    def _post(self, message: tuple[Any, ...]) -> bool:
        """Pickle one message and write it from a thread; False if it cannot go.

        It cannot when the process has ended, an earlier message was not written whole, or this
        one cannot be pickled. The pipe holds 1 MB: the process reads a 3 MB message as it
        comes, and this process goes on meanwhile (the write releases the GIL). A message cut
        short is dropped by the process, which then owes no answer.
        """
        stdin = self.process.stdin
        if stdin is None or not self._wait_posted() or self.process.poll() is not None:
            return False
        try:
            blob = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:
            return False
        self._posting = threading.Thread(
            target=self._write, args=(stdin, blob), name="ikservo-recording-post", daemon=True
        )
        self._posting.start()
        return True

    def _write(self, stdin: IO[bytes], blob: bytes) -> None:
        try:
            stdin.write(blob)
            stdin.flush()
        except Exception:  # a broken pipe (it ended: finish() reads why, if it said)
            self._posted = False

    def _wait_posted(self) -> bool:
        """Wait for the message being written; whether every message so far went whole."""
        if self._posting is not None:
            self._posting.join()
            self._posting = None
        return self._posted

    def close(self) -> None:
        """End the process: it has answered, or its unfinished files are the caller's to drop.

        One that has not answered is killed and waited for, so that it writes no more.
        """
        if self._posting is not None:  # a message on its way to a process that is not done
            self.process.kill()  # so that the write ends (a broken pipe)
            self._wait_posted()
        for pipe in (self.process.stdin, self.process.stdout):
            if pipe is not None:
                with contextlib.suppress(OSError):  # unflushed bytes to a reader that is gone
                    pipe.close()
        if self.process.returncode is None and not self.answered:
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
