"""Rerun recordings of runs. This package is the only place that imports rerun.

One recording per simulation, application id ``ikservo``, an explicit recording id, timelines
``sim_time`` (duration) and ``step`` (sequence). A :class:`Recorder` sends the loop's buffered
data in columns (Arrow record batches: one ``rr.log`` per step would cost more than the physics
step), in two phases around the metrics; :func:`write` is the one-call form. :func:`read` reads a
file back through ``rr.server.Server``. The entities are listed in
:mod:`ikservo.sim.recording.writer`.

Modules: ``columns`` (numpy → Arrow), ``geometry`` (the model's visual geoms), ``scene`` (the
3D scene: link poses, tool frames and paths), ``layout`` (the blueprint), ``writer`` (one
stream), ``recorder`` (the files and live viewers), ``live`` (viewer URLs, spawning a viewer),
``reader``.
"""

from ikservo.sim.recording.columns import matrix_to_xyzw, xyzw
from ikservo.sim.recording.layout import APPLICATION_ID, blueprint
from ikservo.sim.recording.live import url_error
from ikservo.sim.recording.reader import Recorded, read
from ikservo.sim.recording.recorder import Recorder, write
from ikservo.sim.recording.writer import LIMITS_SHOWN_FROM
from ikservo.sim.runs.output import new_recording_id

__all__ = [
    "APPLICATION_ID",
    "LIMITS_SHOWN_FROM",
    "Recorded",
    "Recorder",
    "blueprint",
    "matrix_to_xyzw",
    "new_recording_id",
    "read",
    "url_error",
    "write",
    "xyzw",
]
