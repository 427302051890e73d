"""The ``ikservo`` command line.

User mistakes (any :class:`ikservo.models.errors.IkservoError`, and the OS refusing a file) print
one line on stderr and exit 2; no traceback. Ctrl-C (SIGINT) ends any command within a second with
one line and exit 130: the main thread gets a KeyboardInterrupt as soon as it runs Python again, and
a watchdog thread ends the process if compiled code (which releases the GIL) keeps it away longer.
This module imports only the standard library, so that the heavy imports happen inside :func:`main`,
where an interrupt is handled too. Subcommands are listed in :data:`COMMANDS`.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import argparse

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
GRACE_SECONDS = 0.5  # how long the main thread has to act on an interrupt before the watchdog does

# "module:function" that registers a subcommand on the subparsers; imported by build_parser().
COMMANDS: list[str] = [
    "ikservo.sim.cli.run:add_run",
    "ikservo.sim.cli.inspect:add_inspect",
    "ikservo.sim.cli.ik:add_ik",
    "ikservo.sim.cli.gains:add_gains",
    "ikservo.sim.cli.tune:add_tune",
]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # 50 ms: not before main()

    try:
        return version("ikservo")
    except PackageNotFoundError:  # running from a source tree that was never installed
        return "0+unknown"


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every subcommand."""
    from ikservo.sim.cli.args import Parser, version_action

    parser = Parser(
        prog="ikservo",
        description="Simulation-in-the-loop arm control: IK setpoints, PID servos, MuJoCo.",
    )
    parser.add_argument(
        "--version", action=version_action(_version), nargs=0, help="print the version"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for entry in COMMANDS:
        module, function = entry.split(":")
        getattr(importlib.import_module(module), function)(sub)
    return parser


class _Interrupted(threading.Event):
    """Set once a SIGINT has arrived (the handler below also raises KeyboardInterrupt)."""

    def handler(self, signum: int, frame: object) -> None:
        """Python's SIGINT handler: note the interrupt, then raise as the default one does."""
        self.set()
        raise KeyboardInterrupt


@contextlib.contextmanager
def _watchdog() -> Iterator[tuple[_Interrupted, threading.Event]]:
    """Handle SIGINT for one command: ``(interrupted, acted)`` events.

    ``interrupted`` is set by the signal handler: an extension that turns the KeyboardInterrupt
    into an error of its own (ImportError, ctypes.ArgumentError) is still known to be an
    interrupt. Python runs the handler only between bytecodes, and a compiled kernel can run for
    seconds without returning: the C-level handler also writes to a wakeup pipe that a thread
    waits on, and unless ``acted`` is set within GRACE_SECONDS that thread ends the process with
    exit 130. Only in the main thread (elsewhere signals cannot be handled).
    """
    interrupted, acted = _Interrupted(), threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield interrupted, acted
        return
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    err = os.dup(sys.stderr.fileno()) if _has_fileno(sys.stderr) else 2

    def watch() -> None:
        while data := os.read(read_fd, 64):
            if signal.SIGINT in data and not acted.wait(GRACE_SECONDS):
                os.write(err, b"ikservo: interrupted\n")
                os._exit(EXIT_INTERRUPTED)

    previous_fd = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    previous_handler = signal.signal(signal.SIGINT, interrupted.handler)
    thread = threading.Thread(target=watch, name="ikservo-sigint-watchdog", daemon=True)
    thread.start()
    try:
        yield interrupted, acted
    finally:
        acted.set()
        signal.signal(signal.SIGINT, previous_handler)
        signal.set_wakeup_fd(previous_fd)
        os.close(write_fd)  # the thread reads EOF and ends
        thread.join()
        os.close(read_fd)
        if err != 2:
            os.close(err)


@contextlib.contextmanager
def _collector_off() -> Iterator[None]:
    """Python's cyclic garbage collector off for the command, as it was after it.

    A command imports about a million objects (numpy, MuJoCo, numba, Rerun), and the collector,
    run as they come, walks all of them again and again: 0.1-0.2 s of ``ikservo run circle``'s
    1 s. A command's own objects hold few cycles; one that runs for long (``tune``) turns the
    collector back on once its imports are done (:func:`ikservo.sim.cli.args.collect_from_now`).

    On the way out every object goes to the oldest generation (``freeze`` then ``unfreeze``), as
    if it had survived collections. Left in the youngest, the first allocation after
    ``gc.enable()`` walked them all: 55-90 ms at the end of ``ikservo run circle``.
    """
    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        gc.unfreeze()
        if was_on:
            gc.enable()


def _has_fileno(stream: Any) -> bool:
    try:
        stream.fileno()
    except (AttributeError, OSError, ValueError):  # pytest's capsys replaces stderr
        return False
    return True


def _exit_interrupted(signum: int, frame: object) -> None:
    """SIGINT once the command is done: one line and exit 130, without the teardown."""
    os.write(2, b"ikservo: interrupted\n")
    os._exit(EXIT_INTERRUPTED)


def _exit_now(code: int) -> None:
    """End the console script without the interpreter's teardown (0.3-1 s with Rerun and numba).

    Every file is closed by now: recordings flushed, runs renamed into place.
    """
    signal.signal(signal.SIGINT, _exit_interrupted)
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (BrokenPipeError, ValueError):  # a reader that went away, or a closed stream
        pass
    os._exit(code)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI and return its exit code.

    Args:
        argv: the arguments; None (the console script) reads ``sys.argv`` and ends the process
            when the command is done (skipping the interpreter's teardown) or at once on an
            interrupt.
    """
    if argv is None and "mujoco" not in sys.modules:
        # No command renders: importing mujoco then loads no OpenGL library (50-70 ms here).
        os.environ["MUJOCO_GL"] = "disable"
    if argv is None and "numpy" not in sys.modules:
        # No command multiplies matrices larger than 6 x 6, where BLAS threads never start work.
        # Started, numpy's and scipy's OpenBLAS each spin a thread for 0.1 s of CPU at import,
        # on the core the recording process needs (ikservo.sim.runs.background_recording). A user's
        # own setting stands.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    code: int | None = None
    try:
        with _watchdog() as (interrupted, acted), _collector_off():
            try:
                code = _run(argv)
            except BaseException:
                if not interrupted.is_set():
                    raise
                acted.set()
    except KeyboardInterrupt:  # a second Ctrl-C while the first was handled
        code = None
    if code is not None:
        if argv is None:  # the console script: done, and everything written is closed
            _exit_now(code)
        return code
    if argv is None:  # the console script: end the process now, ignoring further Ctrl-C
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("ikservo: interrupted", file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(EXIT_INTERRUPTED)
    print("ikservo: interrupted", file=sys.stderr)
    return EXIT_INTERRUPTED


def _run(argv: Sequence[str] | None) -> int:
    from ikservo.models.errors import IkservoError, shown_path

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        code: int = args.func(args)
    except IkservoError as exc:  # bad input: 2; a task the arm cannot do (PathError): 1
        print(f"ikservo: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:  # the reader went away (`ikservo ... | head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:  # the OS refused a file we were given or told to write
        where = f"{shown_path(exc.filename)}: " if exc.filename else ""
        print(f"ikservo: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print(
            "ikservo: error: out of memory: ask for a shorter run or fewer seeds", file=sys.stderr
        )
        return EXIT_USAGE
    return code


if __name__ == "__main__":
    sys.exit(main())
