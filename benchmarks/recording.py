"""What the recording costs: a run with it against the same run without it, in the same process.

The run is the shipped ``circle`` scenario as ``sim.run_scenario`` does it in a warm process:
plan, loop, end-effector track and metrics, and the recording in-process. (``ikservo run``
writes its recording from a second process started before planning; what that adds to the
whole command is the last line of ``benchmarks/startup.py``.) With the recording, its streams
open right after the loop and finish after the metrics, into a fresh file. Runs with and without
it alternate, so both see the same machine load, and the cost is the median of the paired
differences (drift cancels), printed as a ratio of the run without it.

Also printed: the recording's own calls (opening and finishing; Rerun encodes and writes on its
own threads meanwhile), the stored blueprint's share (built and sent per file with the public
``send_blueprint``), once-per-process costs, and what each file holds: its size per simulated
second and the share of the growing actual path (one strip per 3D-arm tick).

Run: ``.venv/bin/python benchmarks/recording.py [PAIRS]``
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# Run as a script, this folder comes first on sys.path and benchmarks/ik.py would shadow the ik
# package: put the repository root there instead.
sys.path[0] = str(Path(__file__).resolve().parents[1])
import rerun as rr
from rerun.chunk import RrdReader

from benchmarks._timing import per_call_seconds
from ikservo.sim import recording
from ikservo.sim.loop.planned import run
from ikservo.sim.metrics import compute as metrics
from ikservo.sim.recording import layout
from ikservo.sim.scenario.scenario import load_scenario, to_tables
from ikservo.sim.scenario.toml_writer import dump_toml

PAIRS = 15  # runs with and without the recording, alternated
TRAIL = "/world/actual_path"


def _entity_bytes(path: Path) -> dict[str, int]:
    """Uncompressed Arrow bytes per entity of a file's recording store."""
    out: dict[str, int] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        entity = str(chunk.entity_path)
        out[entity] = out.get(entity, 0) + chunk.to_record_batch().nbytes
    return out


def main() -> None:
    """Print the figures."""
    from ikservo.sim.planning.plan import make_plan

    pairs = int(sys.argv[1]) if len(sys.argv) > 1 else PAIRS
    scenario = load_scenario("circle")
    toml = dump_toml(to_tables(scenario))
    scratch = Path(tempfile.mkdtemp(prefix="ikservo-benchmark-"))
    inside: list[float] = []
    files: list[Path] = []

    def simulate(record: bool) -> tuple[float, float]:
        """One run as ``ikservo run`` does it; return its wall and CPU time (all threads) [s]."""
        start, cpu = time.perf_counter(), time.process_time()
        d = run(make_plan(scenario))
        if not record:
            metrics.compute(d, metrics.ee_track(d))
            return time.perf_counter() - start, time.process_time() - cpu
        files.append(scratch / f"recording{len(files)}.rrd")  # a new file each time
        opening = time.perf_counter()
        with recording.Recorder(d.plan, toml, [files[-1]], ["bench"]) as recorder:
            recorder.open(d)
            opened = time.perf_counter()
            ee = metrics.ee_track(d)
            m = metrics.compute(d, ee)
            finishing = time.perf_counter()
            recorder.finish(ee, m)
        end = time.perf_counter()
        inside.append(opened - opening + end - finishing)
        return end - start, time.process_time() - cpu

    simulate(False)  # warm caches (numba kernels, the plan's imports)
    first = simulate(True)[0] - simulate(False)[0]  # the first recording: blueprint, pandas
    inside.clear()
    bare, recorded = [], []
    for _ in range(pairs):
        bare.append(simulate(False))
        recorded.append(simulate(True))
    (t_run, cpu_run), (added, cpu_added) = (
        np.median(bare, axis=0),
        np.median(np.subtract(recorded, bare), axis=0),
    )

    joints = layout.chain_joints(make_plan(scenario).chain)

    def send_blueprint() -> None:
        rec = rr.RecordingStream(layout.APPLICATION_ID, recording_id="bench")
        rec.set_sinks(rr.FileSink(str(scratch / "blueprint.rrd")))
        layout.send_blueprint(rec, joints)
        rec.disconnect()

    def empty_stream() -> None:
        rec = rr.RecordingStream(layout.APPLICATION_ID, recording_id="bench")
        rec.set_sinks(rr.FileSink(str(scratch / "blueprint.rrd")))
        rec.disconnect()

    blueprint = per_call_seconds(send_blueprint, number=5, repeat=5)
    blueprint -= per_call_seconds(empty_stream, number=5, repeat=5)
    simulated = float(scenario.total_time)
    size = files[-1].stat().st_size
    entities = _entity_bytes(files[-1])
    trail = entities.get(TRAIL, 0) / sum(entities.values())
    shutil.rmtree(scratch)

    print(
        f"circle ({simulated:.2f} s simulated), in-process in a warm process, medians over "
        f"{pairs} alternated pairs:"
    )
    print(f"  run without the recording (plan + loop + metrics): {t_run * 1e3:7.0f} ms   1.000")
    print(
        f"  run with it:                                       {(t_run + added) * 1e3:7.0f} ms"
        f"   {(t_run + added) / t_run:.3f}  (the recording adds {added / t_run:+.1%})"
    )
    print(
        f"  CPU time, every thread: {cpu_run * 1e3:.0f} ms without, the recording adds "
        f"{cpu_added * 1e3:.0f} ms, {cpu_added / cpu_run:+.1%} (Rerun encodes on its own threads)"
    )
    print(
        f"  the recording's own calls: {np.median(inside) * 1e3:.0f} ms "
        f"({np.median(inside) / t_run:.1%} of the run); of them the blueprint "
        f"{blueprint * 1e3:.1f} ms ({blueprint / t_run:.1%})"
    )
    print(f"  once per process, the first recording: {first * 1e3:+.0f} ms more than a run")
    print(
        f"  file: {size / 1e6:.2f} MB, {size / simulated / 1e6:.2f} MB per simulated second; "
        f"the growing actual path is {trail:.1%} of its uncompressed data"
    )


if __name__ == "__main__":
    main()
