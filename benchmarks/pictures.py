"""The README's pictures, from real renders of the shipped scenarios, run afresh.

- ``viewer_circle.png``: ``ikservo run circle``'s recording in Rerun's web viewer as it opens
  (the side panels folded away for the picture): the 3D arm with the desired (green) and actual
  (orange) paths, the end-effector errors, the first joint's tab;
- ``viewer_joint.png``: the plots' tabs of the circle at 1.5 m/s peak, where j1's torque
  saturates (``benchmarks/anti_windup.py``'s first row): j1's tab, in front as it opens;
- ``anti_windup.png``: that circle under each anti-windup mode: the end-effector error and the
  saturating joint's torque against its limit;
- ``report_path.png``, ``report_torque_terms.png``: two of ``ikservo report``'s PNGs of the circle;
- ``env_frame.png``: an ``rgb_array`` frame of ``ikservo/PumaReach-v0`` on the way to its goal.

Each recording is served by this venv's ``rerun --serve-web`` on the loopback and opened in a
headless Chromium through the DevTools protocol (``benchmarks/_devtools.py``,
``benchmarks/_web_viewer.py``); the screenshot is taken once the viewer holds the whole
recording and has stopped drawing. Images are stored as PNGs of at most 256 colours: the
viewer's flat colours and matplotlib's lines lose nothing visible, at a third of the bytes.

Run: ``make pictures`` or ``.venv/bin/python benchmarks/pictures.py [--out docs/images]``. Needs
Chromium (Debian: ``apt-get install -y chromium``; another by ``IKSERVO_CHROMIUM``) and headless
OpenGL for the env (``MUJOCO_GL=egl``, set here if unset). About 2 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
# Run as a script, this folder comes first on sys.path and benchmarks/ik.py would shadow the ik
# package: put the repository root there instead.
ROOT = Path(__file__).resolve().parents[1]
sys.path[0] = str(ROOT)

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from PIL import Image

from benchmarks._devtools import Chromium, Page, find_chromium
from benchmarks._web_viewer import open_viewer, serve, set_panels, settle

BIN = Path(sys.executable).parent
SATURATING = ["--set", "trajectory.duration=0.785"]  # the circle at 1.5 m/s peak
VIEWER = (1280, 720)  # the viewer's picture [px]
TABS = (1280, 1000)  # the viewer's picture cropped to the joint's tab: taller, for taller plots
COLOURS = 256


def say(command: list[str]) -> None:
    """Print a command as a user would type it, then run it (its output kept on failure)."""
    shown = [Path(command[0]).name, *command[1:]]
    print("$", " ".join(f"'{a}'" if " " in a else a for a in shown), flush=True)
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode:
        sys.exit(f"pictures: {shown[0]} exited with {done.returncode}: {done.stderr.strip()}")


def save(image: Image.Image, path: Path) -> None:
    """Write ``image`` as a PNG of at most :data:`COLOURS` colours."""
    rgb = image.convert("RGB")
    rgb.quantize(COLOURS, Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
        path, optimize=True
    )


def saturating_joint(run: Path) -> str:
    """The joint of a run folder that saturates most (``metrics.json``'s saturation_fraction)."""
    metrics = json.loads((run / "metrics.json").read_text())
    fractions = metrics["saturation_fraction"]
    return str(metrics["joints"][int(np.argmax(fractions))])


def screenshot(browser: Chromium, recording: Path, size: tuple[int, int]) -> Image.Image:
    """The viewer's picture of ``recording`` at ``size`` [px], side panels folded away."""
    with serve(recording) as served:
        page = Page(browser, *size)
        open_viewer(page, served.url, min_bytes=recording.stat().st_size // 2)
        set_panels(page, blueprint="hidden", selection="hidden", time="collapsed")
        image = Image.open(io.BytesIO(settle(page)))
    if page.errors:
        sys.exit(f"pictures: the viewer logged errors for {recording}: {page.errors[0]}")
    return image


def joint_tab(viewer: Image.Image) -> Image.Image:
    """The plots' tabs (the tab in front, its name row on top) of a viewer's picture.

    The layout's right column holds the end-effector plots over the tabs, rows 1:3, between the
    viewer's top bar and its collapsed time panel (about 36 and 30 px at this size).
    """
    width, height = viewer.size
    top, bottom = 36, height - 30
    return viewer.crop((width // 2, top + (bottom - top) // 4, width, bottom))


def anti_windup_figure(joint: str, path: Path) -> None:
    """The saturating circle under each anti-windup mode: EE error, ``joint``'s torque."""
    from ikservo.controllers.pid import AntiWindup
    from ikservo.sim.loop.planned import run
    from ikservo.sim.metrics.compute import compute, ee_track
    from ikservo.sim.planning.plan import make_plan
    from ikservo.sim.scenario.scenario import load_scenario

    fig, (error, torque) = plt.subplots(2, 1, figsize=(8.0, 5.6), sharex=True)
    for mode in AntiWindup:
        override = f'servo.anti_windup="{mode.value}"'
        data = run(make_plan(load_scenario("circle", [*SATURATING[1::2], override])))
        ee = ee_track(data)
        (m,) = compute(data, ee)
        j = data.plan.chain.joint_names.index(joint)
        label = f"{mode.value.replace('_', '-')}: {m['ee_position_rms_m'] * 1e3:.1f} mm RMS"
        label += " (the default)" if mode is AntiWindup.BACK_CALCULATION else ""
        error.semilogy(data.t, np.maximum(ee.position[0], 1e-7) * 1e3, lw=1.2, label=label)
        torque.plot(data.t, data.servo.tau[0, :, j], lw=1.2)
    limit = float(np.asarray(data.plan.servo.torque_limit)[j])
    for sign in (1, -1):
        torque.axhline(sign * limit, color="0.3", ls="--", lw=0.8)
    window = data.plan.timeline.approach
    for ax in (error, torque):
        ax.axvspan(window.start_s, window.end_s, color="0.9", zorder=0)
        ax.grid(alpha=0.3)
    error.set(ylabel="EE position error [mm]", ylim=(1e-3, None))
    error.legend(fontsize=8, title="anti-windup (RMS over the path)", title_fontsize=8)
    torque.set(xlabel="time [s]", ylabel=f"{joint} torque [N·m]", xlim=(0.0, float(data.t[-1])))
    torque.text(data.t[-1], limit, f" ±{limit:.0f} N·m limit ", ha="right", va="bottom", fontsize=8)
    fig.suptitle(
        f"circle at 1.5 m/s peak (approach shaded): {joint}'s torque saturates; "
        "how each anti-windup mode recovers",
        fontsize=10,
    )
    fig.tight_layout()
    drawn = io.BytesIO()
    fig.savefig(drawn, format="png", dpi=100)
    plt.close(fig)
    save(Image.open(drawn), path)


def env_frame(path: Path, seed: int = 1, steps: int = 6) -> None:
    """An ``rgb_array`` frame of the reach env, ``steps`` scripted steps toward its goal."""
    import gymnasium as gym

    env = gym.make("ikservo:ikservo/PumaReach-v0", render_mode="rgb_array", width=640, height=480)
    command = env.unwrapped.observation_layout["command_position"]  # type: ignore[attr-defined]
    obs, _ = env.reset(seed=seed)
    for _ in range(steps):  # examples/reach_scripted.py's policy: the command straight at the goal
        action = np.clip((obs["desired_goal"] - obs["observation"][command]) / 0.02, -1.0, 1.0)
        obs, *_ = env.step(action.astype(np.float32))
    frame = env.render()
    env.close()
    assert isinstance(frame, np.ndarray)
    save(Image.fromarray(frame), path)


class Stopwatch:
    """Seconds per step, printed at the end."""

    def __init__(self) -> None:
        """Start the clock."""
        self.start = time.monotonic()
        self.steps: dict[str, float] = {}

    @contextlib.contextmanager
    def step(self, name: str) -> Iterator[None]:
        """Time the block as step ``name``."""
        begun = time.monotonic()
        yield
        self.steps[name] = time.monotonic() - begun

    def __str__(self) -> str:
        """The total and each step's seconds."""
        steps = ", ".join(f"{k} {v:.0f} s" for k, v in self.steps.items())
        return f"{time.monotonic() - self.start:.0f} s ({steps})"


def main() -> None:
    """Make every picture into ``--out``; print what it ran, the sizes and the times."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    out: Path = parser.parse_args().out
    chromium = find_chromium()
    if chromium is None:
        sys.exit("pictures: no Chromium here (Debian: apt-get install -y chromium; or set "
                 "IKSERVO_CHROMIUM)")  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    clock = Stopwatch()
    with tempfile.TemporaryDirectory(prefix="ikservo-pictures-") as folder:
        runs, ikservo = Path(folder), str(BIN / "ikservo")
        circle, saturated = runs / "circle", runs / "saturated"
        with clock.step("runs and report"):
            say([ikservo, "run", "circle", "--out", str(circle)])
            say([ikservo, "run", "circle", *SATURATING, "--out", str(saturated)])
            say([ikservo, "report", str(circle)])
        for name in ("path", "torque_terms"):
            save(Image.open(circle / "report" / f"{name}.png"), out / f"report_{name}.png")
        with Chromium(chromium) as browser:
            print(f"{browser.version}: the viewer's pictures", flush=True)
            with clock.step("viewer_circle"):
                picture = screenshot(browser, circle / "recording.rrd", VIEWER)
                save(picture, out / "viewer_circle.png")
            with clock.step("viewer_joint"):
                tab = joint_tab(screenshot(browser, saturated / "recording.rrd", TABS))
                save(tab, out / "viewer_joint.png")
        with clock.step("anti_windup"):
            anti_windup_figure(saturating_joint(saturated), out / "anti_windup.png")
        with clock.step("env_frame"):
            env_frame(out / "env_frame.png")
    total = 0
    for image in sorted(out.glob("*.png")):
        size, (width, height) = image.stat().st_size, Image.open(image).size
        total += size
        print(f"{image.name:<26} {width:>5}x{height:<4} {size / 1024:6.0f} kB")
    print(f"{total / 1024:.0f} kB in all, in {out}; {clock}")


if __name__ == "__main__":
    main()
