"""The default blueprint stored in every recording: the 3D arm beside the plots, one unit per plot.

Views pick their entities with Rerun's entity-path queries: ``+ path`` includes an entity,
``- path`` excludes one, a trailing ``/**`` takes the whole subtree and ``$origin`` stands for
the view's origin; Rerun has no other wildcard. Every plot has one unit, named in its title and
in its series' names: the end-effector errors, and per joint its position and setpoint, error,
torque with its P, I, D and feedforward terms and its limits, and whether it saturated; the IK's
iterations, residuals, damping and manipulability each in a plot of their own; the gains one plot
per gain across the joints. In the 3D view the actual tool path grows with the time cursor (a
visible time range on that entity alone) while the desired path is shown whole.

The viewer opens on the ``sim_time`` timeline (seconds, as a control engineer reads a response),
and every plot's time axis on the whole run. Rerun's own default for a plot is the whole timeline
only while it is short: a window of ±1000 around the cursor on a sequence timeline spanning more
than 2000 (``step`` counts servo ticks: any run over 2 s at 1 kHz), ±30 s on a time timeline
spanning more than a minute; the cursor ends at the end of the run, so the plots opened on its
last second. A user can still zoom and pan; the blueprint only sets where the plots start.

The blueprint is built once per layout and saved as a blueprint file (``Blueprint.save``); each
recording then loads that file (``log_file_from_path``), as Rerun documents for re-using a
blueprint: about 1 ms per recording, where ``send_blueprint`` logs its ~100 archetypes again.
"""

from __future__ import annotations

import atexit
import functools
import hashlib
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import rerun as rr
import rerun.blueprint as rrb

from ikservo.sim.runs.files import cache_folder

if TYPE_CHECKING:
    from ikservo.ik.chain import Chain

APPLICATION_ID = "ikservo"
TRAIL = "/world/actual_path"  # the actual tool path, one strip per 3D-arm tick
TIMELINE = "sim_time"  # the timeline the viewer opens on


@dataclass(frozen=True)
class JointUnits:
    """The units of one joint's series: a hinge's or a slide's.

    Attributes:
        position: "rad" or "m".
        effort: "N·m" or "N".
    """

    position: str
    effort: str

    @property
    def kp(self) -> str:
        """The proportional gain's unit."""
        return f"{self.effort}/{self.position}"

    @property
    def ki(self) -> str:
        """The integral gain's unit."""
        return f"{self.effort}/({self.position}·s)"

    @property
    def kd(self) -> str:
        """The derivative gain's unit."""
        return f"{self.effort}·s/{self.position}"

    def gain(self, name: str) -> str:
        """The unit of gain ``name`` ("kp", "ki" or "kd")."""
        unit: str = getattr(self, name)
        return unit


def joint_units(revolute: bool) -> JointUnits:
    """The units of a hinge (rad, N·m) or of a slide (m, N)."""
    return JointUnits("rad", "N·m") if revolute else JointUnits("m", "N")


Joints = tuple[tuple[str, bool], ...]  # (name, revolute) per joint of the chain


def chain_joints(chain: Chain) -> Joints:
    """The (name, revolute) of every joint of ``chain``: what the layout depends on."""
    return tuple(zip(chain.joint_names, map(bool, chain.revolute), strict=True))


def _plot(origin: str, name: str, contents: list[str] | None = None) -> rrb.TimeSeriesView:
    """A plot of ``origin`` (or of ``contents`` under it) whose time axis opens on the whole run."""
    whole_run = rrb.TimeRange(rrb.TimeRangeBoundary.infinite(), rrb.TimeRangeBoundary.infinite())
    return rrb.TimeSeriesView(
        origin=origin,
        contents=contents or "$origin/**",
        name=name,
        axis_x=rrb.TimeAxis(view_range=whole_run),
    )


def _joint_tab(name: str, units: JointUnits) -> rrb.Vertical:
    base = f"/joints/{name}"
    return rrb.Vertical(
        _plot(f"{base}/position", f"{name} position [{units.position}]"),
        _plot(f"{base}/error", f"{name} error [{units.position}]"),
        _plot(
            base,
            f"{name} torque, its P/I/D/feedforward terms and limits [{units.effort}]",
            ["+ $origin/torque", "+ $origin/torque_limits"],
        ),
        _plot(f"{base}/saturated", f"{name} saturated (1 = at a limit)"),
        row_shares=[2, 2, 3, 1],
        name=name,
    )


def _gain_plots(joints: Joints) -> list[rrb.TimeSeriesView]:
    """One plot per gain and unit, every joint of that kind in it."""
    views = []
    for gain in ("kp", "ki", "kd"):
        by_unit: dict[str, list[str]] = {}
        for name, revolute in joints:
            by_unit.setdefault(joint_units(revolute).gain(gain), []).append(name)
        views += [
            _plot("/joints", f"{gain} [{unit}]", [f"+ $origin/{n}/gains/{gain}" for n in names])
            for unit, names in by_unit.items()
        ]
    return views


def _ik_plots() -> list[rrb.TimeSeriesView]:
    return [
        _plot("/ik/iterations", "IK iterations"),
        _plot("/ik/position_residual", "IK position residual [m]"),
        _plot("/ik/rotation_residual", "IK rotation residual [rad]"),
        _plot("/ik/damping", "IK damping λ"),
        _plot("/ik/manipulability", "manipulability √det(J Jᵀ)"),
    ]


def _trail_ranges() -> rrb.VisibleTimeRanges:
    """Everything from the start to the time cursor, on both timelines."""
    start = rrb.TimeRangeBoundary.infinite()
    return rrb.VisibleTimeRanges([
        rrb.VisibleTimeRange("sim_time", start=start, end=rrb.TimeRangeBoundary.cursor_relative()),
        rrb.VisibleTimeRange("step", start=start, end=rrb.TimeRangeBoundary.cursor_relative(seq=0)),
    ])  # fmt: skip


@functools.cache
def blueprint(joints: Joints) -> rrb.Blueprint:
    """The default layout of a recording of an arm with ``joints`` ((name, revolute) each)."""
    texts = rrb.Tabs(
        *(
            rrb.TextDocumentView(origin=f"/meta/{doc}", name=doc)
            for doc in ("gains", "metrics", "scenario", "timeline", "versions")
        )
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="/world", name="arm", overrides={TRAIL: _trail_ranges()}),
                texts,
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                rrb.Horizontal(
                    _plot("/ee/position_error", "end-effector position error [m]"),
                    _plot("/ee/orientation_error", "end-effector orientation error [rad]"),
                ),
                rrb.Tabs(
                    *(_joint_tab(name, joint_units(revolute)) for name, revolute in joints),
                    rrb.Vertical(*_ik_plots(), name="IK"),
                    rrb.Vertical(*_gain_plots(joints), name="gains"),
                ),
                row_shares=[1, 3],
            ),
        ),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=False,
    )


@functools.cache
def blueprint_file(joints: Joints) -> Path:
    """The layout as a blueprint file, kept in the user's cache folder from run to run.

    Building it costs 0.25 s in a fresh process (Rerun's blueprint encoding imports pandas, via
    pyarrow); the file is named by what makes it (this module's source, Rerun's version, the
    joints), so a change of any makes a new one. Where the cache folder cannot be written, a
    temporary file serves this process.
    """
    digest = hashlib.sha256(Path(__file__).read_bytes())
    digest.update(f"{rr.__version__}\n{joints!r}".encode())
    name = f"layout-{digest.hexdigest()[:20]}.rbl"
    cached = cache_folder() / name
    if cached.is_file():
        return cached
    try:
        return _save(joints, cached)
    except (OSError, RuntimeError):  # a cache folder that cannot be written (Rerun: its own error)
        folder = Path(tempfile.mkdtemp(prefix="ikservo-blueprint-"))
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        return _save(joints, folder / name)


def _save(joints: Joints, path: Path) -> Path:
    """Write the blueprint to ``path`` whole or not at all (two runs may write it at once)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.{os.getpid()}")
    try:
        blueprint(joints).save(APPLICATION_ID, partial)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path


def send_blueprint(rec: rr.RecordingStream, joints: Joints) -> None:
    """Store the default blueprint in ``rec``, active and default for the application."""
    path = blueprint_file(joints)
    if not path.is_file():  # removed behind our back (a temporary-file cleaner)
        blueprint_file.cache_clear()
        path = blueprint_file(joints)
    rec.log_file_from_path(path)
