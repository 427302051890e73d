"""Recordings read back from the file alone: content against the metrics and against MuJoCo."""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from ikservo.ik.kinematics_many import link_frames
from ikservo.models.loader import load
from ikservo.sim import recording
from ikservo.sim.cli.main import main
from ikservo.sim.loop.planned import run
from ikservo.sim.metrics import compute as metrics
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.planning.trajectory import rpy_pose
from ikservo.sim.recording import layout, matrix_to_xyzw, read, scene, writer, xyzw
from ikservo.sim.recording.writer import _changes
from ikservo.sim.report import summary
from ikservo.sim.scenario.scenario import load_scenario
from tests.sim.cases import KICK


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rec") / "circle"
    assert main(["run", "circle", "--out", str(out), "--set", "duration=2.0"]) == 0
    return out


def test_recording_matches_the_metrics(run_dir: Path) -> None:
    metrics = json.loads((run_dir / "metrics.json").read_text())
    rec = read(run_dir / "recording.rrd")
    assert rec.recording_id == metrics["recording_id"]
    assert rec.metrics["ee_position_rms_m"] == metrics["ee_position_rms_m"]
    assert "[trajectory]" in rec.scenario and rec.versions.startswith("ikservo ")
    assert np.allclose(np.diff(rec.t), 1e-3)
    s = summary(rec)
    assert s["ee_position_rms_m"] == pytest.approx(metrics["ee_position_rms_m"], rel=1e-9)
    for row, rms, sat in zip(
        s["joints"], metrics["joint_rms_rad"], metrics["saturation_fraction"], strict=True
    ):
        assert row["error_rms_rad"] == pytest.approx(rms, rel=1e-9)
        assert row["saturation_fraction"] == pytest.approx(sat, abs=1e-12)
    expected = {"/ee/position_error", "/ee/orientation_error", "/ik/damping", "/ik/manipulability"}
    expected |= {"/ik/iterations", "/ik/position_residual", "/ik/rotation_residual"}
    for j in ("j1", "j6"):
        expected |= {
            f"/joints/{j}/{k}"
            for k in ("position", "error", "torque", "torque_limits", "saturated", "gains/kp")
        }
    assert expected <= set(rec.series)
    assert (
        rec.series["/joints/j2/torque"].shape[1] == 5  # torque, P, I, D, feedforward
        and rec.series["/joints/j2/torque_limits"].shape[1] == 2
    )
    assert rec.paths["desired_path"].shape[1] == 3 and len(rec.paths["actual_path"]) > 100


def test_quaternion_orders() -> None:
    np.testing.assert_array_equal(xyzw(np.array([1.0, 2.0, 3.0, 4.0])), [2.0, 3.0, 4.0, 1.0])
    R = np.array([rpy_pose(0, 0, 0, *a)[:3, :3] for a in ([0.1, 0.2, 0.3], [3.0, -0.5, 1.0])])
    q = matrix_to_xyzw(R)
    for Ri, (x, y, z, w) in zip(R, q, strict=True):  # rebuild R from the quaternion
        back = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])  # fmt: skip
        np.testing.assert_allclose(back, Ri, atol=1e-12)


def _dataset(path: Path) -> Any:
    server = rr.server.Server(host="127.0.0.1", port=0, datasets={"run": [str(path)]})
    return server, server.client().get_dataset("run")


def test_the_arm_moves_as_mujoco_computes_it(run_dir: Path) -> None:
    """Link poses read back equal MuJoCo's at the recorded q, quaternions in Rerun's order."""
    rec = read(run_dir / "recording.rrd")
    server, dataset = _dataset(run_dir / "recording.rrd")
    frame = dataset.filter_contents(["/world/arm/**"]).reader(index="step").to_pandas()
    frame = frame[frame["/world/arm/link3:Transform3D:translation"].notna()].sort_values("step")
    model = load("puma560").model
    data = mujoco.MjData(model)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "link3")
    step = np.asarray(frame["step"])
    assert np.all(np.diff(step)[:-1] == 40) and step[-1] == rec.t.size - 1  # 25 Hz, and the end
    for _, row in frame.iloc[[0, len(frame) // 2, -1]].iterrows():
        k = int(row["step"])
        data.qpos[:6] = [rec.series[f"/joints/j{j}/position"][k, 1] for j in range(1, 7)]
        mujoco.mj_kinematics(model, data)
        (translation,) = row["/world/arm/link3:Transform3D:translation"]
        (quaternion,) = row["/world/arm/link3:Transform3D:quaternion"]
        np.testing.assert_allclose(translation, data.xpos[body], atol=1e-6)  # float32
        expected = xyzw(data.xquat[body])  # q and −q are the same rotation
        sign = np.sign(np.dot(quaternion, expected))
        np.testing.assert_allclose(sign * np.asarray(quaternion), expected, atol=1e-6)
    static = dataset.filter_contents(["/world/**"]).reader(index=None).to_pandas().iloc[0]
    geoms = np.flatnonzero(
        (model.geom_bodyid == body) & (model.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE)
    )
    lengths = static["/world/arm/link3/capsules:Capsules3D:lengths"][0]
    np.testing.assert_allclose(lengths, 2 * model.geom_size[geoms, 1], rtol=1e-6)
    for kind, archetype, column, mj_type in (
        ("cylinders", "Cylinders3D", "centers", mujoco.mjtGeom.mjGEOM_CYLINDER),
        ("boxes", "Boxes3D", "centers", mujoco.mjtGeom.mjGEOM_BOX),
    ):
        for b in range(1, model.nbody):
            ids = np.flatnonzero((model.geom_bodyid == b) & (model.geom_type == mj_type))
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
            key = f"/world/arm/{name}/{kind}:{archetype}:{column}"
            if ids.size == 0:
                assert key not in static
                continue
            centers = np.array([list(c) for c in static[key]])  # each body its own geoms
            np.testing.assert_allclose(centers, model.geom_pos[ids], atol=1e-6)
    del server


def test_series_names_are_stored_once_statically_with_their_units(run_dir: Path) -> None:
    server, dataset = _dataset(run_dir / "recording.rrd")
    static = dataset.filter_contents(["/joints/j2/**", "/ik/**"]).reader(index=None).to_pandas()
    row = static.iloc[0]
    names = {c.split(":")[0]: list(row[c]) for c in static.columns if c.endswith(":names")}
    assert names["/joints/j2/position"] == ["setpoint [rad]", "position [rad]"]
    assert names["/joints/j2/error"] == ["error [rad]"]
    torque = ["torque [N·m]", "P [N·m]", "I [N·m]", "D [N·m]", "feedforward [N·m]"]
    assert names["/joints/j2/torque"] == torque
    assert names["/joints/j2/torque_limits"] == ["+limit [N·m]", "-limit [N·m]"]
    assert names["/joints/j2/gains/kp"] == ["j2 kp [N·m/rad]"]
    assert names["/joints/j2/gains/ki"] == ["j2 ki [N·m/(rad·s)]"]
    assert names["/joints/j2/gains/kd"] == ["j2 kd [N·m·s/rad]"]
    assert names["/ik/position_residual"] == ["position residual [m]"]
    assert names["/ik/rotation_residual"] == ["rotation residual [rad]"]
    del server


@pytest.mark.parametrize(
    ("overrides", "near"),
    [
        (["duration=2.0"], False),
        (["trajectory.duration=0.785", "duration=2.0"], True),
    ],  # 0.25 m/s; 1.5 m/s peak
)
def test_torque_limits_show_only_where_the_torque_comes_near_them(
    tmp_path: Path, overrides: list[str], near: bool
) -> None:
    """The legend keeps the limits; they are drawn where |τ| reaches half of them."""
    data = run(make_plan(load_scenario("circle", overrides)))
    ee = metrics.ee_track(data)
    recording.write(data, ee, metrics.compute(data, ee), "", [tmp_path / "r.rrd"], ["t"])
    server, dataset = _dataset(tmp_path / "r.rrd")
    row = dataset.filter_contents(["/joints/**"]).reader(index=None).to_pandas().iloc[0]
    peak = np.max(np.abs(data.servo.tau[0]), axis=0)
    limit = data.plan.servo.torque_limit
    for j, name in enumerate(data.plan.chain.joint_names):
        visible = list(row[f"/joints/{name}/torque_limits:SeriesLines:visible_series"])
        assert visible == [peak[j] >= writer.LIMITS_SHOWN_FROM * limit[j]] * 2
        colors = list(row[f"/joints/{name}/torque_limits:SeriesLines:colors"])
        assert len(colors) == 2 and colors[0] == colors[1]
    assert np.any(peak >= writer.LIMITS_SHOWN_FROM * limit) == near
    del server


def test_link_poses_by_mujoco_equal_the_chain_s_product_of_exponentials() -> None:
    data = run(make_plan(load_scenario("circle", ["duration=1.5"])))
    ticks = np.arange(0, data.t.size, 40)
    by_chain = link_frames(data.plan.chain, data.q[0, ticks])
    np.testing.assert_allclose(scene.link_poses(data, 0, ticks), by_chain, atol=1e-12)


def test_trail_segments_join_end_to_end() -> None:
    vertices, offsets = scene.trail_segments(np.array([0, 40, 80, 95]))
    assert offsets.tolist() == [0, 41, 82, 98]
    pieces = [vertices[a:b].tolist() for a, b in itertools.pairwise(offsets)]
    assert pieces == [list(range(0, 41)), list(range(40, 81)), list(range(80, 96))]


def _reference_types() -> dict[str, tuple[str, pa.DataType]]:
    """(component type, Arrow type) of every component, as rerun's own archetypes encode it."""
    quat = rr.Quaternion(xyzw=[0.0, 0.0, 0.0, 1.0])
    pose: dict[str, Any] = {"quaternions": [quat], "colors": [[1, 2, 3, 255]]}
    archetypes: list[Any] = [
        rr.Scalars([1.0]),
        rr.SeriesLines(names=["a"], colors=[[1, 2, 3]], visible_series=[True]),
        rr.TextDocument("x", media_type="text/plain"),
        rr.LineStrips3D([[[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]], colors=[[1, 2, 3]]),
        rr.TransformAxes3D(0.1),
        rr.ViewCoordinates.RIGHT_HAND_Z_UP,
        rr.Transform3D(translation=[1.0, 2.0, 3.0], quaternion=quat),
        rr.Capsules3D(lengths=[1.0], radii=[0.1], translations=[[0.0, 0.0, 0.0]], **pose),
        rr.Cylinders3D(lengths=[1.0], radii=[0.1], centers=[[0.0, 0.0, 0.0]], **pose),
        rr.Boxes3D(half_sizes=[[1.0, 1.0, 1.0]], centers=[[0.0, 0.0, 0.0]], **pose),
        rr.Ellipsoids3D(half_sizes=[[1.0, 1.0, 1.0]], centers=[[0.0, 0.0, 0.0]], **pose),
    ]
    out = {}
    for archetype in archetypes:
        for batch in archetype.as_component_batches():
            d = batch.component_descriptor()
            out[d.component] = (d.component_type, batch.as_arrow_array().type)
    return out


def test_hand_built_columns_are_typed_as_rerun_types_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every column the writer builds from buffers has rerun's component type and Arrow type."""
    data = run(make_plan(load_scenario("circle", ["duration=1.5"])))
    ee = metrics.ee_track(data)
    batches: list[pa.RecordBatch] = []
    send = rr.send_record_batch

    def keep(batch: pa.RecordBatch, **kwargs: Any) -> None:
        batches.append(batch)
        send(batch, **kwargs)

    monkeypatch.setattr(rr, "send_record_batch", keep)
    recording.write(data, ee, metrics.compute(data, ee), "", [tmp_path / "r.rrd"], ["t"])
    reference = _reference_types()
    seen = set()
    for batch in batches:
        for field in batch.schema:
            meta = {k.decode(): v.decode() for k, v in (field.metadata or {}).items()}
            if meta["rerun:kind"] == "index":
                continue
            component = meta["rerun:component"]
            kind, arrow = reference[component]
            assert meta["rerun:component_type"] == kind, field.name
            assert meta["rerun:archetype"] == f"rerun.archetypes.{component.split(':')[0]}"
            assert field.type.value_type == arrow, field.name
            seen.add(component)
    assert len(seen) >= 20  # scalars, names, texts, strips, frames, transforms, four geom types


def test_a_diverged_run_is_recorded_until_it_stopped(tmp_path: Path) -> None:
    out = tmp_path / "diverged"
    overrides = ["--set", KICK, "--set", "duration=1.2"]
    assert main(["run", "circle", "--out", str(out), *overrides]) == 1
    m = json.loads((out / "metrics.json").read_text())
    rec = read(out / "recording.rrd")
    error = rec.series["/joints/j1/error"][:, 0]
    stopped = int(np.flatnonzero(np.isnan(error))[0])
    assert m["diverged"] and 0 < stopped < rec.t.size
    assert np.all(np.isfinite(error[:stopped])) and np.all(np.isnan(error[stopped:]))
    gains = rec.series["/joints/j1/gains/kp"]
    assert np.flatnonzero(np.isfinite(gains[:, 0]))[-1] < stopped  # nothing sent after the stop
    assert len(rec.paths["actual_path"]) == stopped  # the path, too, ends where the run stopped


def test_metrics_are_stored_as_strict_json(tmp_path: Path) -> None:
    """JSON has no NaN: a figure that does not exist (a settling time never reached) is null."""
    data = run(make_plan(load_scenario("circle", ["duration=1.5"])))
    ee = metrics.ee_track(data)
    (m,) = metrics.compute(data, ee)
    m |= {"settling_time_s": float("nan"), "peaks": [1.0, float("inf")]}
    recording.write(data, ee, [m], "", [tmp_path / "r.rrd"], ["t"])
    server, dataset = _dataset(tmp_path / "r.rrd")
    row = dataset.filter_contents(["/meta/metrics"]).reader(index=None).to_pandas().iloc[0]

    def refuse(constant: str) -> None:
        raise AssertionError(f"bare {constant} in meta/metrics")

    stored = json.loads(row["/meta/metrics:TextDocument:text"][0], parse_constant=refuse)
    assert stored["settling_time_s"] is None and stored["peaks"] == [1.0, None]
    assert stored["ee_position_rms_m"] == m["ee_position_rms_m"]
    del server


def test_piecewise_constant_series_keep_both_sides_of_each_change() -> None:
    values = np.zeros((10, 1, 2))
    values[4:, 0, 0] = 1.0  # joint 0 steps up between rows 3 and 4; joint 1 is constant
    keep = _changes(values, 10)
    assert keep[0].tolist() == [0, 3, 4, 9] and keep[1].tolist() == [0, 9]
    assert _changes(values, 3)[0].tolist() == [0, 2]  # rows after a divergence do not count
    constant = np.broadcast_to(np.ones((1, 3, 2)), (10, 3, 2))
    assert [k.tolist() for k in _changes(constant, 10)] == [[0, 9], [0, 9]]


def test_the_blueprint_is_built_once_into_the_cache_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    joints = (("j1", True), ("j2", False))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    layout.blueprint_file.cache_clear()
    first = layout.blueprint_file(joints)
    assert first.parent == tmp_path / "cache" / "ikservo" and first.stat().st_size > 0
    stamp = first.stat().st_mtime_ns
    layout.blueprint_file.cache_clear()  # a new process: the file is reused, not rebuilt
    assert layout.blueprint_file(joints) == first and first.stat().st_mtime_ns == stamp
    assert layout.blueprint_file((("j1", True),)) != first  # other joints, another file
    assert sorted(p.name.startswith(".") for p in first.parent.iterdir()) == [False, False]
    (tmp_path / "blocked").write_text("a file where the cache folder would be")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "blocked"))
    layout.blueprint_file.cache_clear()
    fallback = layout.blueprint_file(joints)
    assert fallback.is_file() and not fallback.is_relative_to(tmp_path)
    layout.blueprint_file.cache_clear()


def test_the_recording_s_own_encodings_equal_rerun_s() -> None:
    """Built from buffers (pa.array would import pandas): the same arrays as Rerun makes."""
    from ikservo.sim.recording import columns

    ours = scene._z_up()
    assert ours.equals(
        rr.ViewCoordinates.RIGHT_HAND_Z_UP.as_component_batches()[0].as_arrow_array()
    )
    texts = ["", "gains", "μ-m ✓", "x" * 300]
    assert columns._strings(texts).equals(pa.array(texts, type=pa.string()))
    bits = np.array([True, False, True] * 5)
    assert columns._booleans(bits).equals(pa.array(bits.tolist(), type=pa.bool_()))
