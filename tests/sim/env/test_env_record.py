"""Rerun recordings of reach episodes: one file per episode, readable back; rerun only on demand."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import rerun as rr

import ikservo  # noqa: F401  (registers ikservo/PumaReach-v0)
from ikservo.sim.env import ENV_ID


def test_each_episode_becomes_a_recording_with_the_servo_and_the_task(tmp_path: Path) -> None:
    env = gym.make(ENV_ID, record_dir=str(tmp_path / "eps"), max_episode_steps=6)
    finals = []
    for seed in (0, 1):
        env.reset(seed=seed)
        for _ in range(6):
            *_, info = env.step(np.array([0.3, -0.2, 0.1], np.float32))
        finals.append(info["distance"])
    env.close()
    files = sorted((tmp_path / "eps").iterdir())
    assert [f.name for f in files] == ["episode_00000.rrd", "episode_00001.rrd"]
    with rr.server.Server(host="127.0.0.1", port=0, datasets={"eps": [str(files[1])]}) as server:
        dataset = server.client().get_dataset("eps")
        df = dataset.filter_contents(["/env/**", "/joints/j2/**"]).reader(index="sim_time")
        table = df.to_pandas()
    distance = table["/env/distance:Scalars:scalars"].dropna()
    assert len(distance) == 6 and distance.iloc[-1][0] == finals[1]
    torque = table["/joints/j2/torque:Scalars:scalars"].dropna()
    assert len(torque) == 6 * 40 and len(torque.iloc[0]) == 5  # τ, P, I, D, ff per servo tick


def test_the_env_imports_rerun_only_to_record() -> None:
    code = (
        "import sys, gymnasium as gym\n"
        "env = gym.make('ikservo:ikservo/PumaReach-v0', render_mode='rgb_array', width=16,"
        " height=16)\n"
        "env.reset(seed=0); env.step(env.action_space.sample())\n"
        "print('rerun' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_each_recording_holds_its_own_episode_goal_and_payload(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ikservo.sim.recording import episode

    written: list[episode.Episode] = []
    monkeypatch.setattr(episode, "write_episode", lambda path, ep, *a: written.append(ep))
    env = gym.make(ENV_ID, record_dir=str(tmp_path / "eps"), payload_kg=[0.0, 3.0])
    goals, payloads = [], []
    for seed in (0, 1, 2):
        obs, _ = env.reset(seed=seed)
        goals.append(obs["desired_goal"].copy())
        payloads.append(float(env.unwrapped.core.payload[0]))  # type: ignore[attr-defined]
        env.step(np.zeros(3, np.float32))
    env.close()
    assert len(written) == 3
    for ep, goal, payload in zip(written, goals, payloads, strict=True):
        np.testing.assert_allclose(ep.goal, goal, atol=1e-6)  # the observation is float32
        assert ep.payload_kg == payload
