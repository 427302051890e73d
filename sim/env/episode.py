"""Episodes of the single env, buffered and written as Rerun recordings (``record_dir``).

Each step appends its servo ticks (the setpoint ramp, the measured joints, the torque and its
P, I, D and feedforward terms) and its step-rate values (tool point, reward, distance, success);
at the next reset, or at ``close()``, the episode goes to ``<record_dir>/episode_<k>.rrd`` in one
call of :func:`ikservo.sim.recording.episode.write_episode` (which alone imports rerun, on first
use).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ikservo.models.errors import ConfigError
from ikservo.sim.env.core import ReachCore

Array = npt.NDArray[np.float64]


class EpisodeLog:
    """Buffers one episode at a time of a single-simulation core and writes it when it ends.

    Args:
        folder: where the episode files go (created).
        core: the env's core (one simulation).
    """

    def __init__(self, folder: Path, core: ReachCore) -> None:
        """Create the folder; nothing is written before an episode ends."""
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"record_dir: cannot create {folder}: {exc.strerror}") from None
        self.folder, self.core, self.count = folder, core, 0
        self.seed: int | None = None
        self.goal, self.payload_kg = np.zeros(3), 0.0  # the buffered episode's, from its start
        self.ticks: dict[str, list[Array]] = {}
        self.steps: dict[str, list[Any]] = {}

    def start(self, seed: int | None) -> None:
        """Write the episode that ran (if any) and start buffering a new one."""
        self.flush()
        self.seed = seed
        self.goal, self.payload_kg = self.core.goal[0, :3].copy(), float(self.core.payload[0])
        self.ticks = {k: [] for k in ("q_des", "q", "tau", "p", "i", "d", "ff")}
        self.steps = {k: [] for k in ("ee", "reward", "distance", "is_success")}
        self.steps["ee"].append(self.core.ee[0].copy())

    def step(self, reward: float, info: dict[str, Any]) -> None:
        """Append the step that just ran."""
        c = self.core
        sp, state = c.setpoints, c.state
        k = np.arange(c.ticks)[:, None] * c.spec.servo.dt
        self.ticks["q_des"].append(sp.q[0] + sp.qd[0] * k)
        self.ticks["q"].append(state.measured.q[0].copy())
        for name in ("tau", "p", "i", "d", "ff"):
            self.ticks[name].append(getattr(state.servo, name)[0].copy())
        self.steps["ee"].append(c.ee[0].copy())
        self.steps["reward"].append(reward)
        self.steps["distance"].append(info["distance"])
        self.steps["is_success"].append(float(info["is_success"]))

    def flush(self) -> None:
        """Write the buffered episode, if it has a step."""
        if not self.steps.get("reward"):
            return
        from ikservo.sim.recording.episode import Episode, write_episode

        c = self.core
        ticks = {k: np.concatenate(v) for k, v in self.ticks.items()}
        steps = {k: np.array(v, dtype=np.float64) for k, v in self.steps.items()}
        episode = Episode(
            number=self.count, seed=self.seed, servo_dt=c.spec.servo.dt,
            control_dt=c.config.control_dt, goal=self.goal, payload_kg=self.payload_kg,
            **ticks, **steps,
        )  # fmt: skip
        write_episode(
            self.folder / f"episode_{self.count:05d}.rrd", episode, c.plant.model, c.chain
        )
        self.count += 1
        self.steps = {}

    def close(self) -> None:
        """Write the last episode."""
        self.flush()
