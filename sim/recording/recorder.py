"""Recording a run: one Rerun stream per simulation, to its file and to a live viewer."""

from __future__ import annotations

import sys
from pathlib import Path
from types import TracebackType
from typing import Any

import rerun as rr

from ikservo.sim.loop.planned import RunData
from ikservo.sim.metrics.compute import EETrack
from ikservo.sim.planning.plan import Plan
from ikservo.sim.recording.layout import APPLICATION_ID
from ikservo.sim.recording.live import LIVE_TIMEOUT, NoViewerError, spawn_viewer, unreachable
from ikservo.sim.recording.writer import StreamWriter


class Recorder:
    """One run's recordings: one stream per simulation to its file, and to a live viewer.

    Three phases, as the run's data comes: making the recorder sends what the plan gives (the
    blueprint, the IK series, the geometry, the texts), which can go before the loop;
    :meth:`open`, right after the loop, sends what the run gives (the bulk of the data), so
    Rerun encodes it on its own threads while the caller computes the end-effector track and the
    metrics; :meth:`finish` sends those and flushes. A live viewer (``connect``, ``spawn``) gets
    streams of its own, so a file never waits for the network, and one that cannot be reached
    only warns.

    Args:
        plan: the plan of the run.
        scenario_toml: the resolved scenario.
        paths: output file per simulation, or None (stream only).
        recording_ids: explicit recording id per simulation.
        connect: a viewer's gRPC URL to stream to as well.
        spawn: start a local viewer and stream to it as well.
    """

    def __init__(
        self, plan: Plan, scenario_toml: str, paths: list[Path | None],
        recording_ids: list[str], *, connect: str | None = None, spawn: bool = False,
    ) -> None:  # fmt: skip
        """Open the streams and send what the plan gives."""
        self.files: list[StreamWriter] = []
        self.live: list[StreamWriter] = []
        self.where, self.url = ("a spawned viewer", None) if spawn else (connect, connect)
        try:
            if spawn:
                self.url = spawn_viewer()
            elif connect is not None and (why := unreachable(connect)):
                raise NoViewerError(why)
        except Exception as exc:  # rerun's own errors from spawn, too
            print(f"ikservo: warning: not streaming to {self.where}: {exc}", file=sys.stderr)
            self.url = None
        try:
            for i, (path, rid) in enumerate(zip(paths, recording_ids, strict=True)):
                if path is not None:
                    self.files.append(self._open(rr.FileSink(str(path)), plan, i, rid))
                    self.files[-1].send_plan(scenario_toml)
                if self.url is not None:
                    self._stream_live(plan, i, rid, scenario_toml)
        except BaseException:
            self.close()
            raise

    def open(self, data: RunData) -> None:
        """Send what the run gives to every stream (``data``: the run of the plan)."""
        try:
            for writer in self.files:
                writer.send_run(data)
            for writer in self.live:
                if self.url is None:  # gave up on the viewer
                    break
                try:
                    writer.send_run(data)
                except Exception as exc:  # rerun raises its own errors for viewers that went away
                    self._give_up(writer.rec, exc)
        except BaseException:
            self.close()
            raise

    @staticmethod
    def _open(sink: Any, plan: Plan, i: int, rid: str) -> StreamWriter:
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=rid)
        rec.set_sinks(sink)
        return StreamWriter(rec, plan, i)

    def _stream_live(self, plan: Plan, i: int, rid: str, toml: str) -> None:
        writer = self._open(rr.GrpcSink(str(self.url)), plan, i, rid)
        try:
            writer.send_plan(toml)
            self.live.append(writer)
        except Exception as exc:  # rerun raises its own errors for viewers that went away
            self._give_up(writer.rec, exc)

    def _give_up(self, rec: rr.RecordingStream, exc: Exception) -> None:
        """Warn once and stop streaming live: one timeout, not one per simulation."""
        print(f"ikservo: warning: could not stream to {self.where}: {exc}", file=sys.stderr)
        rec.disconnect()
        self.url = None

    def finish(self, ee: EETrack, metrics: list[dict[str, Any]]) -> None:
        """Send the end-effector track and the metrics, and flush: the files are complete on return.

        Args:
            ee: the end-effector track (from :func:`ikservo.sim.metrics.compute.ee_track`).
            metrics: per-simulation metrics (stored in the recording).
        """
        for writer in self.files:
            writer.finish(ee, metrics[writer.sim])
        for writer in self.files:
            writer.rec.flush()
        for writer in self.live:
            if self.url is None:  # gave up on the viewer
                writer.rec.disconnect()
                continue
            try:
                writer.finish(ee, metrics[writer.sim])
                writer.rec.flush(timeout_sec=LIVE_TIMEOUT)
            except Exception as exc:  # a viewer that stopped listening times out the flush
                self._give_up(writer.rec, exc)
        self.live = []
        self.close()

    def close(self) -> None:
        """Disconnect every stream (a file left unfinished is the caller's to remove)."""
        for writer in (*self.files, *self.live):
            writer.rec.disconnect()
        self.files, self.live = [], []

    def __enter__(self) -> Recorder:
        """Use as a context: the streams are closed on leaving it."""
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Close the streams."""
        self.close()


def write(
    data: RunData,
    ee: EETrack,
    metrics: list[dict[str, Any]],
    scenario_toml: str,
    paths: list[Path | None],
    recording_ids: list[str],
    *,
    connect: str | None = None,
    spawn: bool = False,
) -> None:
    """Write one recording per simulation to ``paths[i]`` in one call (see :class:`Recorder`)."""
    with Recorder(
        data.plan, scenario_toml, paths, recording_ids, connect=connect, spawn=spawn
    ) as rec:
        rec.open(data)
        rec.finish(ee, metrics)
