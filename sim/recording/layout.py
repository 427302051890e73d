"""The default blueprint stored in every recording: the 3D arm beside the error plots."""

from __future__ import annotations

import functools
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
def _storage(joint_names: tuple[str, ...]) -> Any | None:
    """The blueprint's messages, built once per layout; None where this rerun lacks the API."""
    try:
        from rerun.blueprint.api import create_in_memory_blueprint
    except ImportError:
        return None
    memory = create_in_memory_blueprint(
        application_id=APPLICATION_ID, blueprint=blueprint(joint_names)
    )
    return memory.storage


def send_blueprint(rec: rr.RecordingStream, joint_names: tuple[str, ...]) -> None:
    """Store the default blueprint in ``rec`` (active and default for the application).

    ``rec.send_blueprint`` logs the blueprint again, ~70 archetypes, on every call (~11 ms);
    this builds them once and sends the stored messages, as ``rr.send_blueprint`` does inside.
    """
    storage = _storage(joint_names)
    if storage is not None:
        try:
            from rerun_bindings import send_blueprint as send_stored

            send_stored(storage, True, True, recording=rec.to_native())
            return
        except (ImportError, TypeError, AttributeError):  # another rerun: use the public API
            pass
    rec.send_blueprint(blueprint(joint_names))
