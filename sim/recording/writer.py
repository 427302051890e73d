"""Writing Rerun recordings of runs (see :mod:`sim.recording`).

One recording per simulation, application id ``ikservo``, an explicit recording id, timelines
``sim_time`` (duration) and ``step`` (sequence). Everything is buffered by the loop and sent in
columns (``send_columns``): one ``rr.log`` per step would cost more than the physics step.

Entities:
- ``meta/scenario``, ``meta/versions``, ``meta/metrics``, ``meta/gains`` — static text (TOML,
  versions, the metrics JSON, the gains table);
- ``world/arm/<body>`` — link poses over time (MuJoCo's quaternion (w, x, y, z) reordered to
  Rerun's (x, y, z, w)), each with the model's visual geoms as static children;
- ``world/desired_path``, ``world/actual_path`` — the tool paths; ``world/target``,
  ``world/tool`` — the desired and actual tool frames over time;
- ``ee/position_error`` [m], ``ee/orientation_error`` [rad];
- ``joints/<j>/position`` (setpoint, position) [rad], ``error`` [rad], ``torque`` [N·m],
  ``torque_limits`` (±limit), ``terms`` (P, I, D, feedforward) [N·m], ``saturated``, ``gains``
  (kp, ki, kd); the last three are piecewise constant and sent where they change;
- ``ik/iterations``, ``ik/residual`` (position [m], rotation [rad]), ``ik/damping``,
  ``ik/manipulability`` — at the IK rate.
Series names are logged once, statically. A default blueprint is stored in the file.
"""

from __future__ import annotations

import functools
import json
import sys
import uuid
from importlib.metadata import version
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb

from sim.loop import RunData
from sim.metrics import EETrack
from sim.recording.columns import matrix_to_xyzw, names_batch, rotate_by, scalars_batch, xyzw

Array = npt.NDArray[np.float64]
APPLICATION_ID = "ikservo"
ARM_RATE_HZ = 25.0  # the 3D arm and the tool frames are sent at this rate (series: servo rate)
_GEOMS = {
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
}


def new_recording_id() -> str:
    """Return a fresh recording id."""
    return str(uuid.uuid4())


@functools.cache
def versions() -> str:
    """The software versions, one per line."""
    names = ("ikservo", "mujoco", "numpy", "control", "rerun-sdk", "numba")
    return "\n".join(f"{n} {version(n)}" for n in names)


def _times(t: Array) -> list[rr.TimeColumn]:
    return [
        rr.TimeColumn("sim_time", duration=t),
        rr.TimeColumn("step", sequence=np.arange(t.size)),
    ]


class _Writer:
    """Sends one simulation's data to one recording stream."""

    def __init__(self, rec: rr.RecordingStream, data: RunData, sim: int) -> None:
        self.rec, self.data, self.sim = rec, data, sim
        self.groups: dict[str, tuple[Array, npt.NDArray[np.int64], dict[str, Array]]] = {}
        self.names: dict[str, list[str]] = {}
        self.sparse: dict[str, tuple[npt.NDArray[np.int64], Array]] = {}

    def series(
        self, path: str, values: npt.ArrayLike, names: list[str], group: str = "servo",
        t: Array | None = None, step: npt.NDArray[np.int64] | None = None,
    ) -> None:  # fmt: skip
        """Queue a time series (K, columns); groups share their sample times (servo ticks)."""
        array = np.asarray(values, dtype=np.float64)
        array = array.reshape(array.shape[0], -1)
        if group not in self.groups:
            t = self.data.t if t is None else t
            self.groups[group] = (t, np.arange(t.size) if step is None else step, {})
        self.groups[group][2][f"/{path}"] = array
        self.names[f"/{path}"] = names

    def steps(self, path: str, values: Array, names: list[str]) -> None:
        """Queue a piecewise-constant series (K, m) only where it changes (and at both ends).

        The samples on each side of a change keep its step shape in the plots; gains and the
        saturation flags change rarely, so this sends a few rows instead of K.
        """
        values = values.reshape(values.shape[0], -1)
        change = np.flatnonzero(np.any(np.diff(values, axis=0) != 0, axis=1))
        keep = np.unique(np.r_[0, change, change + 1, values.shape[0] - 1])
        self.sparse[f"/{path}"] = (keep, values[keep])
        self.names[f"/{path}"] = names

    def send(self) -> None:
        """Send every queued series: one Arrow record batch per group, and the names statically."""
        for t, step, columns in self.groups.values():
            rr.send_record_batch(scalars_batch(t, step, columns), recording=self.rec)
        if self.sparse:  # one batch on the union of their change points, nulls elsewhere
            rows = np.unique(np.concatenate([keep for keep, _ in self.sparse.values()]))
            columns = {}
            for path, (keep, values) in self.sparse.items():
                full = np.full((rows.size, values.shape[1]), np.nan)
                full[np.searchsorted(rows, keep)] = values
                columns[path] = full
            batch = scalars_batch(self.data.t[rows], rows, columns)
            rr.send_record_batch(batch, recording=self.rec)
        rr.send_record_batch(names_batch(self.names), recording=self.rec, index=None)

    def meta(self, scenario_toml: str, metrics: dict[str, Any]) -> None:
        rec, plan = self.rec, self.data.plan
        rr.log(
            "meta/scenario",
            rr.TextDocument(scenario_toml, media_type="text/plain"),
            static=True,
            recording=rec,
        )
        rr.log("meta/versions", rr.TextDocument(versions()), static=True, recording=rec)
        rr.log(
            "meta/metrics",
            rr.TextDocument(json.dumps(metrics, indent=1), media_type="text/plain"),
            static=True,
            recording=rec,
        )
        g = plan.gains
        rows = "\n".join(
            f"| {j} | {g.kp[i]:.6g} | {g.ki[i]:.6g} | {g.kd[i]:.6g} |"
            for i, j in enumerate(plan.chain.joint_names)
        )
        table = "| joint | kp | ki | kd |\n|---|---|---|---|\n" + rows
        rr.log(
            "meta/gains",
            rr.TextDocument(table, media_type="text/markdown"),
            static=True,
            recording=rec,
        )

    def joints(self) -> None:
        d, plan, i = self.data, self.data.plan, self.sim
        limits = plan.servo.torque_limit
        for j, name in enumerate(plan.chain.joint_names):
            base = f"joints/{name}"
            q, q_des = d.q[i, :, j], d.q_des[:, j]
            out = d.terms[i, :, :, j]  # (K, 6): τ, P, I, D, ff, saturated
            self.series(f"{base}/position", np.stack([q_des, q], 1), ["setpoint", "position"])
            self.series(f"{base}/error", q - q_des, ["error"])
            self.series(f"{base}/torque", out[:, 0], ["torque"])
            limit = np.full((q.size, 2), [limits[j], -limits[j]])
            self.steps(f"{base}/torque_limits", limit, ["+limit", "-limit"])
            self.series(f"{base}/terms", out[:, 1:5], ["P", "I", "D", "feedforward"])
            self.steps(f"{base}/saturated", out[:, 5], ["saturated"])
            self.steps(f"{base}/gains", d.gains[i, :, :, j], ["kp", "ki", "kd"])

    def end_effector(self, ee: EETrack) -> tuple[Array, Array]:
        self.series("ee/position_error", ee.position[self.sim], ["position error [m]"])
        self.series("ee/orientation_error", ee.rotation[self.sim], ["orientation error [rad]"])
        return ee.T[self.sim], ee.T_d

    def ik(self) -> None:
        plan = self.data.plan
        tr, t = plan.tracking, plan.t_ik
        step = np.round(t / self.data.plan.rates.servo_dt).astype(np.int64)
        residual = np.stack([tr.position_error, tr.rotation_error], 1)
        self.series("ik/iterations", tr.iterations, ["iterations"], "ik", t, step)
        self.series("ik/residual", residual, ["position [m]", "rotation [rad]"], "ik", t, step)
        self.series("ik/damping", tr.damping, ["damping"], "ik", t, step)
        self.series("ik/manipulability", tr.manipulability, ["manipulability"], "ik", t, step)

    def world(self, T: Array, T_d: Array) -> None:
        rec, d = self.rec, self.data
        rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, recording=rec)
        ok = np.isfinite(T[:, 0, 3])
        rr.log(
            "world/desired_path",
            rr.LineStrips3D([T_d[:, :3, 3]], colors=[[60, 200, 90]]),
            static=True,
            recording=rec,
        )
        rr.log(
            "world/actual_path",
            rr.LineStrips3D([T[ok, :3, 3]], colors=[[230, 120, 40]]),
            static=True,
            recording=rec,
        )
        every = max(1, round(1.0 / (ARM_RATE_HZ * (d.t[1] - d.t[0]))))
        idx = np.arange(0, d.t.size, every)
        idx = idx[ok[idx]]
        times = _times(d.t[idx])
        times[1] = rr.TimeColumn("step", sequence=idx)
        for path, poses in (("world/target", T_d[idx]), ("world/tool", T[idx])):
            rr.log(path, rr.TransformAxes3D(0.08), static=True, recording=rec)
            quat = matrix_to_xyzw(poses[:, :3, :3])
            columns = rr.Transform3D.columns(translation=poses[:, :3, 3], quaternion=quat)
            rr.send_columns(path, indexes=times, columns=columns, recording=rec)
        self.arm(idx, times)

    def arm(self, idx: Array, times: list[Any]) -> None:
        rec, d, plan = self.rec, self.data, self.data.plan
        model, chain = plan.loaded.model, plan.chain
        data = mujoco.MjData(model)
        xpos = np.empty((idx.size, model.nbody, 3))
        xquat = np.empty((idx.size, model.nbody, 4))
        for k, tick in enumerate(idx):
            data.qpos[chain.qpos_adr] = d.q[self.sim, tick]
            mujoco.mj_kinematics(model, data)
            xpos[k], xquat[k] = data.xpos, data.xquat
        for b in range(1, model.nbody):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
            path = f"world/arm/{name}"
            columns = rr.Transform3D.columns(translation=xpos[:, b], quaternion=xyzw(xquat[:, b]))
            rr.send_columns(path, indexes=times, columns=columns, recording=rec)
            self.geoms(path, model, np.flatnonzero(model.geom_bodyid == b))

    def geoms(self, path: str, model: mujoco.MjModel, ids: npt.NDArray[np.int64]) -> None:
        """Log a body's visual geoms, one archetype per geom type, poses as instance poses."""
        for kind in ("capsule", "cylinder", "box", "sphere", "ellipsoid"):
            sel = [g for g in ids if _GEOMS.get(int(model.geom_type[g])) == kind]
            if not sel:
                continue
            size, pos = model.geom_size[sel], model.geom_pos[sel]
            quat = model.geom_quat[sel]
            colors = (np.clip(model.geom_rgba[sel], 0, 1) * 255).astype(np.uint8)
            q = xyzw(quat)
            if kind == "capsule":  # Rerun's capsule starts at its origin and runs along +z
                axis = np.array([rotate_by(qq, [0.0, 0.0, 1.0]) for qq in quat])
                start = pos - axis * size[:, 1:2]
                shape: Any = rr.Capsules3D(
                    lengths=2 * size[:, 1],
                    radii=size[:, 0],
                    translations=start,
                    quaternions=q,
                    colors=colors,
                )
            elif kind == "cylinder":
                shape = rr.Cylinders3D(
                    lengths=2 * size[:, 1],
                    radii=size[:, 0],
                    centers=pos,
                    quaternions=q,
                    colors=colors,
                )
            elif kind == "box":
                shape = rr.Boxes3D(half_sizes=size, centers=pos, quaternions=q, colors=colors)
            else:
                radii = np.repeat(size[:, :1], 3, 1) if kind == "sphere" else size
                shape = rr.Ellipsoids3D(half_sizes=radii, centers=pos, quaternions=q, colors=colors)
            rr.log(f"{path}/{kind}s", shape, static=True, recording=self.rec)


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
                name=f"{j} torque",
            ),
            rrb.TimeSeriesView(origin=f"joints/{j}/terms", name=f"{j} P/I/D/ff"),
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


def write(
    data: RunData,
    metrics: list[dict[str, Any]],
    scenario_toml: str,
    paths: list[Path | None],
    recording_ids: list[str],
    ee: EETrack,
    *,
    connect: str | None = None,
    spawn: bool = False,
) -> None:
    """Write one recording per simulation to ``paths[i]`` (None: stream only).

    Args:
        data: the run.
        metrics: per-simulation metrics (stored in the recording).
        scenario_toml: the resolved scenario.
        paths: output file per simulation, or None.
        recording_ids: explicit recording id per simulation.
        ee: the end-effector track (from :func:`sim.metrics.ee_track`).
        connect: a viewer's gRPC URL to stream to as well.
        spawn: start a local viewer and stream to it as well.
    """
    for i, (path, rid) in enumerate(zip(paths, recording_ids, strict=True)):
        if path is not None:
            rec = rr.RecordingStream(APPLICATION_ID, recording_id=rid)
            rec.set_sinks(rr.FileSink(str(path)))
            _send(rec, data, i, metrics[i], scenario_toml, ee)
            rec.flush()
        if connect is not None or spawn:
            _stream_live(data, i, metrics[i], scenario_toml, ee, rid, connect, spawn)


LIVE_TIMEOUT = 5.0  # [s] to wait for a live viewer before going on without it


def _stream_live(
    data: RunData, i: int, metrics: dict[str, Any], toml: str, ee: EETrack, rid: str,
    connect: str | None, spawn: bool,
) -> None:  # fmt: skip
    """Send the same recording to a live viewer; a viewer that cannot be reached only warns.

    It is a stream of its own, so the file never waits for the network.
    """
    live = rr.RecordingStream(APPLICATION_ID, recording_id=rid)
    try:
        if spawn:
            live.spawn(connect=True)
        else:
            assert connect is not None
            live.set_sinks(rr.GrpcSink(connect))
        _send(live, data, i, metrics, toml, ee)
        live.flush(timeout_sec=LIVE_TIMEOUT)
    except Exception as exc:  # rerun raises its own errors for unreachable viewers
        where = "a spawned viewer" if spawn else connect
        print(f"ikservo: warning: could not stream to {where}: {exc}", file=sys.stderr)
    finally:
        live.disconnect()


def _send(
    rec: rr.RecordingStream, data: RunData, i: int, metrics: dict[str, Any], toml: str,
    ee: EETrack,
) -> None:  # fmt: skip
    """Send simulation i's whole recording to one stream."""
    plan = data.plan
    rec.send_recording_name(f"{plan.scenario.name} seed {plan.scenario.seed + i}")
    rec.send_blueprint(blueprint(tuple(plan.chain.joint_names)))
    w = _Writer(rec, data, i)
    w.meta(toml, metrics)
    w.joints()
    T, T_d = w.end_effector(ee)
    w.ik()
    w.world(T, T_d)
    w.send()
