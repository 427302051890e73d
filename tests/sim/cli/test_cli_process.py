"""The console script as a process: its timings from the process start, and what it leaves
running (the garbage collector, BLAS threads) for the recording process's core."""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ikservo.sim.cli.main import _collector_off, main
from tests.sim.cases import SHORT_FLAGS

PHASES = ("plan_seconds", "loop_seconds", "metrics_seconds", "recording_seconds")


def test_timings_cover_the_command_and_every_simulation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["run", "disturbance_pulse", "--set", "duration=1.6", "--seeds", "2"]
    assert main([*argv, "--out", str(tmp_path / "t")]) == 0
    summary = capsys.readouterr().out
    m = json.loads((tmp_path / "t" / "metrics.json").read_text())
    assert m["simulations"] == 2 and all(m[k] > 0 for k in PHASES)
    assert m["total_seconds"] >= sum(m[k] for k in PHASES)
    simulated = 2 * m["simulated_seconds"]  # every simulation counts
    assert m["realtime_factor"] == pytest.approx(simulated / m["total_seconds"], rel=1e-12)
    assert m["loop_realtime_factor"] == pytest.approx(simulated / m["loop_seconds"], rel=1e-12)
    assert "wall_seconds" not in m and all("realtime_factor" not in r for r in m["runs"])
    line = next(x for x in summary.splitlines() if x.startswith("time: "))
    assert "2 simulations x 1.60 s = 3.20 s simulated in" in line
    assert all(f"{p} " in line for p in ("plan", "loop", "metrics", "recording"))
    assert "start-up, imports and the rest" in line
    assert "mean ± std over 2 seeds" in summary


def test_the_total_counts_from_the_process_start(tmp_path: Path) -> None:
    ikservo = Path(sys.executable).with_name("ikservo")
    argv = [str(ikservo), "run", "circle", *SHORT_FLAGS, "--no-record", "--json"]
    start = time.perf_counter()
    done = subprocess.run([*argv, "--out", str(tmp_path / "p")], capture_output=True, text=True)
    wall = time.perf_counter() - start
    assert done.returncode == 0, done.stderr
    m = json.loads(done.stdout)
    before_the_phases = m["total_seconds"] - sum(m[k] for k in PHASES)
    assert before_the_phases > 0.05  # importing numpy, MuJoCo and numba cannot be faster
    tick = 1 / os.sysconf("SC_CLK_TCK")  # /proc gives the start in whole ticks, rounded down
    assert m["total_seconds"] < wall + tick


_THREADS_AFTER_NUMPY = (
    "import os, sys\n"
    "import ikservo.sim.cli.main\n"
    "assert 'gymnasium' not in sys.modules and 'numpy' not in sys.modules\n"
    "def command(argv):\n"
    "    import numpy, scipy.linalg\n"
    "    print(os.environ.get('OPENBLAS_NUM_THREADS'), len(os.listdir('/proc/self/task')))\n"
    "    return 0\n"
    "ikservo.sim.cli.main._run = command\n"
    "sys.argv = ['ikservo']\n"
    "ikservo.sim.cli.main.main()\n"
)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in /proc")
@pytest.mark.parametrize(("given", "expected"), [(None, "1"), ("2", "2")])
def test_the_console_script_starts_no_blas_threads(
    given: str | None, expected: str, tmp_path: Path
) -> None:
    """Each OpenBLAS started (numpy's, scipy's) would spin a thread on the other core.

    The script is a file named ``ikservo``, as the console script is: importing ``ikservo`` then
    registers no gym env (which would import gymnasium and numpy before the command starts).
    """
    script = tmp_path / "ikservo"
    script.write_text(_THREADS_AFTER_NUMPY)
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:  # a user's own setting stands
        env["OPENBLAS_NUM_THREADS"] = given
    done = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    setting, threads = done.stdout.split()
    assert setting == expected
    if given is None:
        assert int(threads) == 2  # the main thread and the Ctrl-C watchdog


def test_the_collector_comes_back_on_with_nothing_young_to_walk() -> None:
    """A command runs with the collector off; after it, what it made is in the oldest generation.

    Left in the youngest, the first collection after the command walks it all (55-90 ms at the
    end of ``ikservo run circle``, which has imported about a million objects by then).
    """
    young: list[int] = []

    def count_young(phase: str, info: dict[str, int]) -> None:
        if phase == "start" and not young:
            young.append(len(gc.get_objects(generation=0)))

    threshold = gc.get_threshold()[0]
    gc.collect()
    gc.callbacks.append(count_young)
    try:
        with _collector_off():
            assert not gc.isenabled()
            kept: list[list[int]] = [[] for _ in range(20 * threshold)]  # a command's imports, say
        assert gc.isenabled()
        made: list[list[int]] = [[] for _ in range(2 * threshold)]  # the next collection comes
    finally:
        gc.callbacks.remove(count_young)
    assert kept and made and young and young[0] < 2 * threshold, young
    gc.disable()
    try:
        with _collector_off():
            pass
        assert not gc.isenabled()  # as it was before the command
    finally:
        gc.enable()
