"""Writing Rerun recordings of runs (see :mod:`ikservo.sim.recording`).

One recording per simulation, application id ``ikservo``, an explicit recording id, timelines
``sim_time`` (duration) and ``step`` (sequence). Everything is buffered by the loop and sent in
columns as Arrow record batches: one ``rr.log`` per step would cost more than the physics step.

A :class:`~ikservo.sim.recording.recorder.Recorder` drives one ``StreamWriter`` per stream in three
phases: :meth:`StreamWriter.send_plan` (what the plan gives: the blueprint, the IK series, the
geometry, the texts), :meth:`StreamWriter.send_run` (what the loop gives), then
:meth:`StreamWriter.finish` (what the end-effector track and the metrics give). The first can
go before the loop has run (``ikservo run``'s recording process sends it then).

Entities:
- ``meta/scenario``, ``meta/versions``, ``meta/metrics``, ``meta/timeline``, ``meta/gains`` —
  static text (TOML, versions, the metrics JSON, the rates and phase windows as JSON, the gains);
- ``world/arm/<body>`` — link poses over time (MuJoCo's quaternion (w, x, y, z) reordered to
  Rerun's (x, y, z, w)), each with the model's visual geoms as static children;
- ``world/desired_path`` — the desired tool path, static; ``world/actual_path`` — the actual
  one, one strip per 3D-arm tick holding the servo ticks since the previous one (the blueprint
  shows every strip up to the time cursor, so the path grows as the timeline is scrubbed);
  ``world/target``, ``world/tool`` — the desired and actual tool frames over time;
- ``ee/position_error`` [m], ``ee/orientation_error`` [rad];
- ``joints/<j>/position`` (setpoint, position) [rad], ``error`` [rad], ``torque`` (the torque
  and its P, I, D and feedforward terms) [N·m], ``torque_limits`` (±limit) [N·m], ``saturated``
  (0/1), ``gains/kp``, ``gains/ki``, ``gains/kd``; the last four are piecewise constant and sent
  where they change (a slide joint's are in m and N);
- ``ik/iterations``, ``ik/position_residual`` [m], ``ik/rotation_residual`` [rad],
  ``ik/damping``, ``ik/manipulability`` — at the IK rate.
Series names, with their units, are logged once, statically; the limits are hidden in the
torque plot where the torque stays below ``LIMITS_SHOWN_FROM`` of them (the legend shows them).
A default blueprint is stored in the file.
"""

from __future__ import annotations

import functools
import json
from importlib.metadata import version
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
import rerun as rr

from ikservo.sim.loop.planned import GainTrace, RunData
from ikservo.sim.metrics.compute import EETrack
from ikservo.sim.metrics.schema import strict_json
from ikservo.sim.planning.plan import Plan
from ikservo.sim.planning.timeline import Timeline
from ikservo.sim.recording import scene
from ikservo.sim.recording.columns import Batch, Mask
from ikservo.sim.recording.layout import JointUnits, chain_joints, joint_units, send_blueprint

Array = npt.NDArray[np.float64]
LIMITS_SHOWN_FROM = 0.5  # torque limits are drawn where |torque| reaches this fraction of them
_LIMIT_RGB = (200, 40, 40)


@functools.cache
def versions() -> str:
    """The software versions, one per line (from the installed metadata where not imported)."""
    loaded = {"mujoco": mujoco.__version__, "numpy": np.__version__, "rerun-sdk": rr.__version__}
    names = ("ikservo", "mujoco", "numpy", "control", "rerun-sdk", "numba")
    return "\n".join(f"{n} {loaded.get(n) or version(n)}" for n in names)


def _changes(values: Array, end: int) -> list[npt.NDArray[np.int64]]:
    """Rows to keep of piecewise-constant series (K, m, n): per n, where any of m changes.

    The rows on each side of a change keep its step shape in the plots; only the first ``end``
    rows (before a divergence) count.
    """
    if values.strides[0] == 0:  # broadcast along time: constant
        return [np.unique([0, end - 1])] * values.shape[2]
    changed = np.any(np.diff(values[:end], axis=0) != 0, axis=1)  # (end − 1, n)
    return [
        np.unique(np.r_[0, c, c + 1, end - 1]) for c in (np.flatnonzero(col) for col in changed.T)
    ]


def timeline_record(timeline: Timeline) -> dict[str, Any]:
    """The run's rates [s] and phase windows, as ``meta/timeline`` stores them (JSON)."""
    r = timeline.rates
    t = timeline
    windows = (t.approach, t.path, t.hold, t.tracking, t.whole_run)
    return {
        "rates": {"physics_dt_s": r.physics_dt, "servo_dt_s": r.servo_dt, "ik_dt_s": r.ik_dt},
        "windows": {w.name: {"start_s": w.start_s, "end_s": w.end_s} for w in windows},
    }


def _piecewise_labels(kind: str, joint: str, u: JointUnits) -> list[str]:
    """The series names of a joint's piecewise-constant entity ``kind``."""
    if kind == "torque_limits":
        return [f"+limit [{u.effort}]", f"-limit [{u.effort}]"]
    if kind == "saturated":
        return ["saturated (0/1)"]
    gain = kind.removeprefix("gains/")
    return [f"{joint} {gain} [{u.gain(gain)}]"]


def _gain_values(gains: GainTrace, i: int) -> list[tuple[str, Array]]:
    """Simulation i's gains as (name, values (K, 1, n)); a constant stays a broadcast view."""
    return [(name, getattr(gains, name)[i][:, None, :]) for name in ("kp", "ki", "kd")]


def send_batch(rec: rr.RecordingStream, batch: Batch) -> None:
    """Send a :class:`~sim.recording.columns.Batch` to ``rec``, static or on its timelines."""
    if batch.static:
        rr.send_record_batch(batch.build(), recording=rec, index=None)
    else:
        rr.send_record_batch(batch.build(), recording=rec)


class StreamWriter:
    """Sends one simulation's recording to one stream (a file's or a live viewer's).

    Args:
        rec: the stream, its sink set.
        plan: the plan of the run.
        sim: which simulation of the run.
    """

    def __init__(self, rec: rr.RecordingStream, plan: Plan, sim: int) -> None:
        """Write simulation ``sim`` of a run of ``plan`` to ``rec``."""
        self.rec, self.plan, self.sim = rec, plan, sim
        self.static = Batch()  # texts, paths, geometry, series names: sent at the end of a phase
        self.labels: list[tuple[str, list[str]]] = []  # each series' names, by entity path
        self.joints = chain_joints(plan.chain)
        self.units: list[JointUnits] = [joint_units(revolute) for _, revolute in self.joints]
        # from the run, set by send_run(): the run, the ticks that ran (fewer if it diverged),
        # True past them, and the servo ticks of the 3D scene
        self.data: RunData
        self.end: int
        self.nulls: Mask | None
        self.ticks: npt.NDArray[np.int64]

    def _send(self, batch: Batch) -> None:
        send_batch(self.rec, batch)

    def _send_static(self) -> None:
        self.static.names(self.labels)
        self._send(self.static)
        self.static, self.labels = Batch(), []

    def send_plan(self, scenario_toml: str) -> None:
        """Send what the plan gives: name, blueprint, IK series, world and geometry, texts."""
        plan, i = self.plan, self.sim
        self.rec.send_recording_name(f"{plan.scenario.name} seed {plan.scenario.seed + i}")
        send_blueprint(self.rec, self.joints)
        self._ik()
        scene.world(self.static, plan.loaded.model)
        self.meta(scenario_toml)
        self._send_static()

    def send_run(self, data: RunData) -> None:
        """Send what the loop gives: the joint series, the piecewise-constant ones, the arm."""
        self.data = data
        diverged = int(data.diverged[self.sim])
        self.end = data.t.size if diverged < 0 else max(diverged, 1)
        self.nulls = np.arange(data.t.size) >= self.end if self.end < data.t.size else None
        self.ticks = scene.arm_ticks(self.plan.timeline.rates.servo_dt, self.end)
        self._servo()
        self._piecewise_constant()
        self._send(scene.arm(data, self.sim, self.ticks))
        self._send_static()

    def finish(self, ee: EETrack, metrics: dict[str, Any]) -> None:
        """Send what the metrics give: the end-effector error, paths and frames, the metrics."""
        d, i = self.data, self.sim
        batch = Batch(d.t)
        for path, values, label in (
            ("/ee/position_error", ee.position[i], "position error [m]"),
            ("/ee/orientation_error", ee.rotation[i], "orientation error [rad]"),
        ):
            self._scalars(batch, path, values, [label], self.nulls)
        self._send(batch)
        self.frames(ee.T[i], ee.T_d)
        text = json.dumps(strict_json(metrics), indent=1, allow_nan=False)  # JSON has no NaN
        self.static.text("/meta/metrics", text)
        self._send_static()

    def _servo(self) -> None:
        d, i, nulls = self.data, self.sim, self.nulls
        batch = Batch(d.t)
        q, q_des, sv = d.q[i], d.q_des, d.servo  # (K, n), (K, n), terms (N, K, n)
        # joint-major copies, one per quantity: each joint's block is then contiguous
        position = np.ascontiguousarray(np.stack([q_des.T, q.T], axis=2))  # (n, K, 2)
        error = np.ascontiguousarray((q - q_des).T)  # (n, K)
        names = ["torque", "P", "I", "D", "feedforward"]
        parts = [sv.tau[i], sv.p[i], sv.i[i], sv.d[i], sv.ff[i]]
        if d.plan.observer.on:  # its compensation τ̂, a series of its own
            names.append("observer")
            parts.append(sv.observer[i])
        torque = np.ascontiguousarray(np.stack(parts, axis=2).transpose(1, 0, 2))  # (n, K, terms)
        for j, (name, u) in enumerate(zip(d.plan.chain.joint_names, self.units, strict=True)):
            base = f"/joints/{name}"
            x, f = u.position, u.effort
            self._scalars(
                batch, f"{base}/position", position[j], [f"setpoint [{x}]", f"position [{x}]"],
                nulls,
            )  # fmt: skip
            self._scalars(batch, f"{base}/error", error[j], [f"error [{x}]"], nulls)
            terms = [f"{term} [{f}]" for term in names]
            self._scalars(batch, f"{base}/torque", torque[j], terms, nulls)
        self._send(batch)

    def _piecewise_constant(self) -> None:
        """Torque limits, saturation and gains: one batch on the union of their change points."""
        d, i, end = self.data, self.sim, self.end
        limit, joints = d.plan.servo.torque_limit, d.plan.chain.joint_names
        limits = np.broadcast_to(np.stack([limit, -limit])[None], (d.t.size, 2, len(joints)))
        sparse: dict[str, tuple[npt.NDArray[np.int64], Array, list[str]]] = {}
        kinds = [
            ("torque_limits", limits),
            ("saturated", d.servo.saturated[i, :, None]),
            *((f"gains/{name}", values) for name, values in _gain_values(d.gains, i)),
        ]
        for kind, values in kinds:  # values (K, m, n)
            for j, keep in enumerate(_changes(values, end)):
                labels = _piecewise_labels(kind, joints[j], self.units[j])
                sparse[f"/joints/{joints[j]}/{kind}"] = (keep, values[keep, :, j], labels)
        rows = np.unique(np.concatenate([keep for keep, _, _ in sparse.values()]))
        batch = Batch(d.t[rows], rows)
        for path, (keep, values, labels) in sparse.items():
            at = np.searchsorted(rows, keep)
            full = np.zeros((rows.size, values.shape[1]))
            full[at] = values
            missing = np.ones(rows.size, dtype=bool)
            missing[at] = False
            self._scalars(batch, path, full, labels, missing)
        self._send(batch)
        self._limit_style(limit)

    def _limit_style(self, limit: Array) -> None:
        """Color the torque limits, and hide them where the torque stays far below them."""
        peak = np.nanmax(np.abs(self.data.servo.tau[self.sim, : self.end]), axis=0)  # (n,)
        shown = peak >= LIMITS_SHOWN_FROM * limit
        for name, visible in zip(self.data.plan.chain.joint_names, shown, strict=True):
            self.static.series_style(f"/joints/{name}/torque_limits", [_LIMIT_RGB] * 2, visible)

    def _ik(self) -> None:
        """IK iterations, residuals, damping and manipulability, at the IK rate."""
        plan = self.plan
        tr, t = plan.tracking, plan.timeline.t_ik
        batch = Batch(t, np.round(t / plan.timeline.rates.servo_dt).astype(np.int64))
        for path, values, label in (
            ("/ik/iterations", tr.iterations, "iterations"),
            ("/ik/position_residual", tr.position_error, "position residual [m]"),
            ("/ik/rotation_residual", tr.rotation_error, "rotation residual [rad]"),
            ("/ik/damping", tr.damping, "damping λ"),
            ("/ik/manipulability", tr.manipulability, "manipulability"),
        ):
            self._scalars(batch, path, values, [label], None)
        self._send(batch)

    def _scalars(
        self, batch: Batch, path: str, values: npt.ArrayLike, labels: list[str],
        nulls: Mask | None,
    ) -> None:  # fmt: skip
        """Add a Scalars column to ``batch``; its series names go out with the static parts."""
        batch.scalars(path, np.asarray(values, dtype=np.float64), nulls)
        self.labels.append((path, labels))

    def meta(self, scenario_toml: str) -> None:
        """The static texts: scenario, versions, the timeline's rates and windows, the gains."""
        g, joints = self.plan.gains, self.plan.chain.joint_names
        u = self.units
        rows = "\n".join(
            f"| {j} | {g.kp[i]:.6g} {u[i].kp} | {g.ki[i]:.6g} {u[i].ki} | {g.kd[i]:.6g} {u[i].kd} |"
            for i, j in enumerate(joints)
        )
        self.static.text("/meta/scenario", scenario_toml)
        self.static.text("/meta/versions", versions())
        self.static.text("/meta/timeline", json.dumps(timeline_record(self.plan.timeline)))
        table = "| joint | kp | ki | kd |\n|---|---|---|---|\n" + rows
        self.static.text("/meta/gains", table, "text/markdown")

    def frames(self, T: Array, T_d: Array) -> None:
        """The desired and the growing actual tool path, and the target and tool frames."""
        for batch in scene.tool(self.static, self.data.t, self.ticks, T, T_d):
            self._send(batch)
