"""A recording in Rerun's web viewer, in a headless Chromium driven through the DevTools protocol.

It guards the stored blueprint against a rerun-sdk upgrade whose viewer no longer reads it: the
venv's ``rerun --serve-web`` serves a short recording, the page must load it without a console
error, hold all of its entities and the stored layout (opening on ``sim_time``, the plots on the
whole run), and draw a picture that is not blank. Skipped where no Chromium is installed
(Debian: ``apt-get install -y chromium``; ``.ci/run`` installs it). About a minute on 2 cores.
"""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from benchmarks._devtools import Chromium, Page, find_chromium
from benchmarks._web_viewer import active_store, open_viewer, serve
from ikservo.sim import recording
from ikservo.sim.loop.planned import run
from ikservo.sim.metrics import compute as metrics
from ikservo.sim.planning.plan import make_plan
from ikservo.sim.scenario.scenario import load_scenario
from tests.sim.recording.stored_blueprint import (
    INFINITE,
    kind,
    opening_timeline,
    store_rows,
    time_axis_bounds,
    title,
    views,
)

CHROMIUM = find_chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium here (Debian: apt-get install -y chromium)"
)
WIDTH, HEIGHT = 1280, 720  # [CSS px]


@pytest.fixture(scope="module")
def browser() -> Iterator[Chromium]:
    assert CHROMIUM is not None
    with Chromium(CHROMIUM) as chromium:
        yield chromium


def test_the_web_viewer_shows_the_recording_as_stored(browser: Chromium, tmp_path: Path) -> None:
    data = run(make_plan(load_scenario("circle", ["trajectory.duration=1.0"])))
    ee = metrics.ee_track(data)
    path = tmp_path / "circle.rrd"
    recording.write(data, ee, metrics.compute(data, ee), "", [path], ["web"])
    with serve(path) as served:
        page = Page(browser, WIDTH, HEIGHT)
        open_viewer(page, served.url, min_bytes=path.stat().st_size // 2)
        shot = Image.open(io.BytesIO(page.screenshot())).convert("RGB")
        held = active_store(page, "recording", tmp_path / "held.rrd")
        layout = active_store(page, "blueprint", tmp_path / "layout.rbl")
    assert page.errors == [], "\n".join(page.errors)

    stored = store_rows(path, False)
    missing = stored.keys() - store_rows(held, False).keys()
    assert not missing, f"the viewer lacks {sorted(missing)[:5]}"
    active, written = store_rows(layout, True), store_rows(path, True)
    assert sorted(title(active, v) for v in views(active)) == sorted(
        title(written, v) for v in views(written)
    )  # the stored layout is the active one
    assert opening_timeline(active) == "sim_time"
    plots = [v for v in views(active) if kind(active, v) == "TimeSeries"]
    assert all(time_axis_bounds(active, v) == (INFINITE, INFINITE) for v in plots)

    assert shot.size == (WIDTH, HEIGHT)
    pixels = np.asarray(shot, dtype=np.float64)
    arm = pixels[HEIGHT // 10 : HEIGHT * 2 // 3, : WIDTH // 2]  # the 3D view, left of the plots
    assert len(shot.getcolors(WIDTH * HEIGHT) or []) > 500, "a blank or flat screenshot"
    assert arm.std() > 10.0 and len(np.unique(arm.reshape(-1, 3), axis=0)) > 200, "no 3D arm"
