"""The default blueprint stored in every recording: the 3D arm beside the error plots."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path
from typing import Any

import rerun as rr
import rerun.blueprint as rrb

APPLICATION_ID = "ikservo"


@functools.cache
def blueprint(joint_names: tuple[str, ...]) -> rrb.Blueprint:
    """The default layout: the 3D view beside the error plots, per-joint tabs, and the gains."""
    joint_tabs = [
        rrb.Vertical(
            rrb.TimeSeriesView(origin=f"joints/{j}/position", name=f"{j} position"),
            rrb.TimeSeriesView(origin=f"joints/{j}/error", name=f"{j} error"),
            rrb.TimeSeriesView(
                origin=f"joints/{j}",
                contents=[f"joints/{j}/torque", f"joints/{j}/torque_limits"],
                name=f"{j} torque and P/I/D/ff terms",
            ),
            name=j,
        )
        for j in joint_names
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="arm"),
                rrb.TextDocumentView(origin="meta/gains", name="gains"),
                row_shares=[4, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="ee", name="end-effector error"),
                rrb.Tabs(
                    *joint_tabs,
                    rrb.TimeSeriesView(origin="ik", name="IK"),
                    rrb.TimeSeriesView(origin="joints", contents="joints/*/gains", name="gains"),
                ),
                row_shares=[1, 2],
            ),
        ),
        collapse_panels=False,
    )


@functools.cache
def _chunks(joint_names: tuple[str, ...]) -> list[Any] | None:
    """The blueprint's chunks, built once per layout; None where this rerun lacks the API."""
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "layout.rbl"
        blueprint(joint_names).save(APPLICATION_ID, str(path))
        reader = RrdReader(path)
        (store,) = reader.blueprints()
        chunks: list[Any] = reader.stream(store=store).to_chunks()
        return chunks


def send_blueprint(rec: rr.RecordingStream, joint_names: tuple[str, ...]) -> None:
    """Store the default blueprint in ``rec`` (active and default for the application).

    ``rec.send_blueprint`` logs the blueprint again, ~70 archetypes, on every call (~11 ms).
    This builds it once, then replays its chunks into a fresh blueprint stream and sends that,
    as ``rr.send_blueprint`` does inside (1-2 ms). A sent blueprint stream is consumed: it
    cannot be sent twice.
    """
    chunks = _chunks(joint_names)
    if chunks is not None:
        try:
            import rerun_bindings as bindings

            native = bindings.new_blueprint(
                application_id=APPLICATION_ID,
                make_default=False,
                make_thread_default=False,
                default_enabled=True,
            )
            stream = rr.RecordingStream._from_native(native)
            stream.send_chunks(chunks)
            storage = stream.memory_recording().storage
            bindings.send_blueprint(storage, True, True, recording=rec.to_native())
            return
        except (ImportError, TypeError, AttributeError):  # another rerun: use the public API
            pass
    rec.send_blueprint(blueprint(joint_names))
