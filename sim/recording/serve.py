"""The recording process that :mod:`sim.runs.background_recording` starts (also ``python -m`` this).

It imports Rerun (about 0.25 s) and makes a throwaway recording (the first one in a process costs
about 40 ms more: the blueprint's and the Arrow conversions' first calls) while the command that
started it imports and plans on the other core. Then it takes one run's recordings in three
messages, as :class:`ikservo.sim.recording.recorder.Recorder` takes them in three phases (files
only: a live viewer is served in-process):

1. ``("prepare", plan, scenario_toml, paths, recording_ids)``, right after planning: it opens
   the files and sends what the plan gives (the blueprint, the IK series, the geometry, the
   texts) while the caller runs the loop;
2. ``("open", run)``, right after the loop (``run``: the :class:`~ikservo.sim.loop.planned.RunData`
   fields but the plan): it sends the run while the caller computes the metrics;
3. ``("finish", ee, metrics)``: it sends the rest, flushes, and answers; then it ends.

Each message is one pickle on stdin; the answer is one pickle, ``("done", None)`` or
``("failed", exception)``, on the stdout it was started with (anything a library prints goes to
stderr instead). It ignores Ctrl-C (the caller handles it) and ends when stdin closes.
"""

from __future__ import annotations

import gc
import os
import pickle
import signal
import sys
from typing import Any, BinaryIO, NoReturn

import numpy as np
import rerun as rr

from ikservo.sim.loop.planned import RunData
from ikservo.sim.recording.columns import Batch
from ikservo.sim.recording.layout import APPLICATION_ID, send_blueprint
from ikservo.sim.recording.recorder import Recorder
from ikservo.sim.recording.writer import send_batch


def _warm_up() -> None:
    """Make a small recording into the null device: the first one in a process pays once."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id="warm-up")
    rec.set_sinks(rr.FileSink(os.devnull))
    send_blueprint(rec, (("joint", True), ("slide", False)))
    series, names = Batch(np.arange(4.0)), Batch()
    series.scalars("/warm/up", np.zeros((4, 2)))
    names.names([("/warm/up", ["a", "b"])])
    names.text("/warm/text", "warm-up")
    send_batch(rec, series)
    send_batch(rec, names)
    rec.flush()
    rec.disconnect()


def _answer(out: BinaryIO, kind: str, value: Any) -> None:
    """Write one answer; an exception that cannot be pickled goes as its type and text."""
    try:
        message = pickle.dumps((kind, value), protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:
        message = pickle.dumps((kind, RuntimeError(f"{type(value).__name__}: {value}")))
    out.write(message)
    out.flush()


def _message(jobs: BinaryIO, kind: str) -> list[Any] | None:
    """The next message's fields, if it is one of ``kind``; None if there is none to read.

    A message cut short (the caller went away, or failed to pickle it) is none: the caller
    records in-process, and no answer is owed.
    """
    try:
        got, *fields = pickle.load(jobs)
    except Exception:
        return None
    return fields if got == kind else None


def serve(jobs: BinaryIO, out: BinaryIO) -> int:
    """Take one run's three messages from ``jobs``; answer on ``out``. Return the exit status."""
    prepared = _message(jobs, "prepare")
    if prepared is None:  # nothing to record (the caller did not need it), or no plan to read
        return 0
    recorder: Recorder | None = None
    try:
        plan, toml, paths, ids = prepared
        recorder = Recorder(plan, toml, paths, ids)
        opening = _message(jobs, "open")
        if opening is None:  # no run came (the caller failed or was stopped): it drops the files
            return 1
        (fields,) = opening
        recorder.open(RunData(plan=plan, **fields))
        closing = _message(jobs, "finish")
        if closing is None:  # the files stay unfinished: the caller drops them
            return 1
        recorder.finish(*closing)
    except BaseException as error:
        _answer(out, "failed", error)
        return 1
    finally:
        if recorder is not None:
            recorder.close()
    _answer(out, "done", None)
    return 0


def main() -> NoReturn:
    """Serve one run on stdin and the original stdout (which becomes stderr for the rest).

    Then end at once: every file is closed, and the interpreter's teardown (Rerun's threads,
    about a million objects) would take 50-100 ms of CPU from the command that started it.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    _warm_up()
    gc.freeze()  # the imports' objects are never walked by the collector again: 30-50 ms less
    gc.enable()
    code = serve(sys.stdin.buffer, out)
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
