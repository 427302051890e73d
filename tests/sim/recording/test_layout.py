"""The blueprint stored in the recordings, read back from the files: every view shows stored data.

Each view's entity query is resolved as Rerun resolves it (``+``/``-`` rules, a trailing ``/**``
for a subtree, ``$origin``; the most specific rule wins, the last of equals) against the entities
the file holds, so a query that matches nothing, or uses a wildcard Rerun does not have, fails.
"""

from __future__ import annotations

import itertools
import re
import socket
import subprocess
import sys
import time
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from benchmarks._web_viewer import stop
from ikservo.sim import recording
from ikservo.sim.loop.planned import run
from ikservo.sim.metrics import compute as metrics
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.recording import live
from ikservo.sim.recording.layout import TIMELINE, TRAIL
from ikservo.sim.scenario.scenario import load_scenario
from tests.sim.recording.stored_blueprint import (
    INFINITE,
    Rows,
    kind,
    opening_timeline,
    store_rows,
    time_axis_bounds,
    title,
    views,
)

SHOWS = {  # what a view needs among its entities to draw anything
    "TimeSeries": {"Scalars:scalars"},
    "3D": {f"{a}:{c}" for a, c in (("LineStrips3D", "strips"), ("Capsules3D", "lengths"),
                                   ("Cylinders3D", "lengths"), ("Boxes3D", "half_sizes"))},
    "TextDocument": {"TextDocument:text"},
}  # fmt: skip


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One recording of the PUMA (6 joints) and one of the planar 2R arm."""
    out = {}
    for name, overrides in (("circle", ["trajectory.duration=1.0"]), ("planar_2r", [])):
        data = run(make_plan(load_scenario(name, overrides)))
        ee = metrics.ee_track(data)
        path = tmp_path_factory.mktemp("layout") / f"{name}.rrd"
        recording.write(data, ee, metrics.compute(data, ee), "", [path], [name])
        out[name] = path
    return out


def resolve(query: Iterable[str], origin: str, entities: Iterable[str]) -> set[str]:
    """The entities a view's query selects, by Rerun's rules for entity-path filters."""
    origin = "/" + origin.strip("/")
    rules = []
    for order, expression in enumerate(query):
        body = expression.strip()
        include = not body.startswith("-")
        body = body.lstrip("+-").strip().replace("$origin", origin)
        subtree = body.endswith("/**")
        path = "/" + body.removesuffix("/**").strip("/")
        assert "*" not in path, f"{expression!r}: Rerun has no such wildcard"
        depth = 0 if path == "/" else path.count("/")
        rules.append((path, subtree, (depth, not subtree, order), include))

    def included(entity: str) -> bool:
        matching = [
            (rank, include)
            for path, subtree, rank, include in rules
            if entity == path or (subtree and (path == "/" or entity.startswith(path + "/")))
        ]
        return max(matching)[1] if matching else False

    return {e for e in entities if included(e)}


def test_the_resolver_follows_rerun_s_documented_example() -> None:
    query = ["+ /world/**", "- /world", "- /world/car/**", "+ /world/car/driver"]
    entities = ["/world", "/world/car/driver", "/world/car/hood", "/world/house", "/other"]
    assert resolve(query, "/", entities) == {"/world/car/driver", "/world/house"}
    assert resolve(["$origin/**"], "world/car", entities) == {
        "/world/car/driver",
        "/world/car/hood",
    }
    with pytest.raises(AssertionError, match="no such wildcard"):
        resolve(["joints/*/gains"], "/", entities)


def _unit(series: str) -> str | None:
    found = re.search(r"\[([^]]+)\]$", series)
    return found.group(1) if found else None


@pytest.mark.parametrize("name", ["circle", "planar_2r"])
def test_every_view_shows_stored_data_in_one_unit(files: dict[str, Path], name: str) -> None:
    layout, data = store_rows(files[name], True), store_rows(files[name], False)
    all_views = views(layout)
    assert len(all_views) == sum(1 for p in layout if re.fullmatch(r"/view/[-0-9a-f]+", p))
    for view in all_views:
        spec = layout[view]
        kind = spec["ViewBlueprint:class_identifier"].as_py()[0]
        title = spec["ViewBlueprint:display_name"].as_py()[0]
        query = layout[f"{view}/ViewContents"]["ViewContents:query"].as_py()
        shown = resolve(query, spec["ViewBlueprint:space_origin"].as_py()[0], data)
        with_data = [e for e in shown if SHOWS[kind] & data[e].keys()]
        assert with_data, f"view {title!r} ({query}) shows no stored entity"
        if kind == "TimeSeries":  # one unit per plot, named in its title
            names = [n for e in with_data for n in data[e]["SeriesLines:names"].as_py()]
            units = {_unit(n) for n in names}
            assert len(units) == 1, f"view {title!r} mixes units: {names}"
            (unit,) = units
            assert unit is None or f"[{unit}]" in title, (title, names)
    titles = [layout[v]["ViewBlueprint:display_name"].as_py()[0] for v in all_views]
    joints = {"circle": 6, "planar_2r": 2}[name]
    assert sum(t.endswith(" position [rad]") for t in titles) == joints
    assert {"kp [N·m/rad]", "ki [N·m/(rad·s)]", "kd [N·m·s/rad]"} <= set(titles)


def test_the_actual_path_grows_with_the_time_cursor(files: dict[str, Path]) -> None:
    """One strip per 3D-arm tick, joined end to end, shown from the start up to the cursor."""
    reader = RrdReader(files["circle"])
    strips: dict[int, list[list[float]]] = {}
    tool: dict[int, list[float]] = {}
    for chunk in reader.stream().to_chunks():
        path, batch = str(chunk.entity_path), chunk.to_record_batch()
        if path in (TRAIL, "/world/tool") and not chunk.is_static:
            column = "LineStrips3D:strips" if path == TRAIL else "Transform3D:translation"
            steps, values = batch["step"].to_pylist(), batch[column].to_pylist()
            for step, value in zip(steps, values, strict=True):
                (strips if path == TRAIL else tool)[step] = value[0]
    ticks = sorted(tool)
    assert sorted(strips) == ticks[1:] and np.all(np.diff(ticks)[:-1] == 40)
    for before, tick in itertools.pairwise(ticks):  # a strip starts where the previous one ended
        np.testing.assert_allclose(strips[tick][0], tool[before], atol=1e-6)
        np.testing.assert_allclose(strips[tick][-1], tool[tick], atol=1e-6)
        assert len(strips[tick]) == tick - before + 1  # every servo tick in between
    rec = recording.read(files["circle"])
    assert ticks[-1] == rec.t.size - 1 and len(rec.paths["actual_path"]) == rec.t.size
    layout = store_rows(files["circle"], True)
    (override,) = [p for p in layout if p.endswith(f"/ViewContents/overrides{TRAIL}/visualizers")]
    view = override.split("/ViewContents")[0]
    assert layout[view]["ViewBlueprint:class_identifier"].as_py() == ["3D"]
    ranges = layout[override]["VisibleTimeRanges:ranges"].values  # one per timeline
    assert sorted(ranges.field("timeline").to_pylist()) == ["sim_time", "step"]
    bounds = ranges.field("range")
    start, end = bounds.field("start"), bounds.field("end")
    assert isinstance(start, pa.UnionArray) and isinstance(end, pa.UnionArray)
    assert start.type_codes.to_pylist() == [3, 3]  # Infinite: from the start of the run
    assert end.type_codes.to_pylist() == [1, 1]  # CursorRelative...
    assert end.field(1).to_pylist() == [0, 0]  # ...at the cursor itself


def test_every_recording_stores_the_default_blueprint_and_activates_it(tmp_path: Path) -> None:
    """The blueprint file is saved once per process and loaded by every recording after it."""
    data = run(make_plan(load_scenario("circle", ["duration=1.5"])))
    ee = metrics.ee_track(data)
    paths: list[Path | None] = [tmp_path / "a.rrd", tmp_path / "b.rrd"]
    for path in paths:
        recording.write(data, ee, metrics.compute(data, ee), "", [path], ["t"])
    rerun = str(Path(sys.executable).with_name("rerun"))
    for path in paths:
        assert path is not None
        out = subprocess.run(
            [rerun, "rrd", "print", "-vv", str(path)], capture_output=True, text=True, check=True
        ).stdout
        (activation,) = [line for line in out.splitlines() if "BlueprintActivationCommand" in line]
        assert "make_active: true" in activation and "make_default: true" in activation
        stores = set(re.findall(r'Blueprint,\s*"ikservo",\s*"(rec_\w+)"', out))
        assert stores == {activation.split('"')[3]}  # one store: the layout's, and it is active
        assert len(views(store_rows(path, True))) > 30  # a tab per joint, IK, gains, texts


def _opens_on_sim_time_with_whole_run_plots(rows: Rows) -> None:
    """The time panel opens on sim_time; every plot's time axis spans the whole run."""
    assert opening_timeline(rows) == TIMELINE == "sim_time"
    plots = [v for v in views(rows) if kind(rows, v) == "TimeSeries"]
    assert len(plots) > 10
    for view in plots:  # Rerun's fallback would open a run over 2 s on a window near its end
        assert time_axis_bounds(rows, view) == (INFINITE, INFINITE), title(rows, view)


@pytest.mark.parametrize("name", ["circle", "planar_2r"])
def test_the_viewer_opens_on_sim_time_and_the_whole_run(files: dict[str, Path], name: str) -> None:
    _opens_on_sim_time_with_whole_run_plots(store_rows(files[name], True))


@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # a stream saved as it came
def test_a_live_viewer_gets_the_same_blueprint(tmp_path: Path) -> None:
    """``--connect`` (and ``--spawn``, the same stream) sends the layout the files store.

    A ``rerun`` that listens on a free loopback port saves what it receives: the stream a live
    viewer would get, read back like a file.
    """
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    saved = tmp_path / "live.rrd"
    rerun = str(Path(sys.executable).with_name("rerun"))
    server = subprocess.Popen(
        [rerun, "--bind", "127.0.0.1", "--port", str(port), "--save", str(saved)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    try:
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        deadline = time.monotonic() + 30
        while live.unreachable(url, timeout=0.2) and time.monotonic() < deadline:
            time.sleep(0.1)
        data = run(make_plan(load_scenario("circle", ["duration=1.5"])))
        ee = metrics.ee_track(data)
        recording.write(data, ee, metrics.compute(data, ee), "", [None], ["live"], connect=url)
        size, deadline = -1, time.monotonic() + 30  # the server writes as it receives
        while time.monotonic() < deadline and (size < 0 or saved.stat().st_size != size):
            size = saved.stat().st_size if saved.exists() else -1
            time.sleep(0.5)
    finally:
        stop(server)  # the venv's rerun script and the server binary it runs
    rows = store_rows(saved, True)
    _opens_on_sim_time_with_whole_run_plots(rows)
    assert len(views(rows)) > 30  # a tab per joint, IK, gains, texts
