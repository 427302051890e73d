"""Every refusal of the reach env starts with the id it was made as, not ``PumaReach-v0``'s.

Generated: every registered id (and the default id on another arm) × the single env made by
``gymnasium.make`` and the native vector env of ``gymnasium.make_vec`` × a refusal of each kind
(a bad keyword argument at construction, reset's options, step's action, compute_reward's goals,
compute_terminated's info). An env built directly from its class names the class's default id;
one registered under a user's own id names that id.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import ikservo  # noqa: F401  (registers the ids)
from ikservo.models.errors import ConfigError
from ikservo.sim.env import ENV_ID, REGISTERED
from ikservo.sim.env.reach import PumaReachEnv
from ikservo.sim.env.vector import PumaReachVectorEnv

N = 2
MADE: list[tuple[str, dict[str, Any]]] = [(i, {}) for i in REGISTERED] + [
    (i, {"model": "stanford"}) for i in REGISTERED
]
KINDS = ("single", "vector")


def _make(env_id: str, kind: str, **kwargs: Any) -> Any:
    if kind == "single":
        return gym.make(env_id, **kwargs)
    return gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)


def _message(call: Callable[[], Any]) -> str:
    with pytest.raises(ConfigError) as caught:
        call()
    return str(caught.value)


@pytest.fixture(scope="module", params=[(m, k) for m in MADE for k in KINDS], ids=str)
def made(request: pytest.FixtureRequest) -> tuple[str, str, Any]:
    (env_id, kwargs), kind = request.param
    env = _make(env_id, kind, **kwargs)
    env.reset(seed=0)
    return env_id, kind, env


def _refusals(kind: str, env: Any) -> dict[str, Callable[[], Any]]:
    u = env.unwrapped
    actions = "abc" if kind == "single" else np.zeros((N + 1, u.core.action_size))
    goal = np.zeros(u.core.goal_size)
    return {
        "options": lambda: env.reset(options={"gaol": [0.5, 0.0, 0.5]}),
        "action": lambda: env.step(actions),
        "compute_reward": lambda: u.compute_reward(goal, goal[:2], None),
        "compute_terminated": lambda: u.compute_terminated(goal, goal, {}),
    }


def test_each_refusal_names_the_id_the_env_was_made_as(made: tuple[str, str, Any]) -> None:
    env_id, kind, env = made
    for what, call in _refusals(kind, env).items():
        line = _message(call)
        assert line.startswith(f"{env_id}: "), (what, line)
        assert not line.startswith(f"{env_id}: {env_id}"), (what, line)  # named once


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("env_id", list(REGISTERED))
def test_a_bad_keyword_argument_names_the_id_being_made(env_id: str, kind: str) -> None:
    for kwargs in ({"reward_typ": "dense"}, {"model": "stanford", "control_dt": 0.0405}):
        line = _message(lambda kw=kwargs: _make(env_id, kind, **kw))  # type: ignore[misc]
        assert line.startswith(f"{env_id}: "), line
    line = _message(lambda: _make(env_id, kind, render_mode="rgb"))
    assert line.startswith(f"{env_id}: render_mode: 'rgb' is not allowed"), line


def test_an_env_built_directly_names_its_class_default_id() -> None:
    assert PumaReachEnv.default_id == PumaReachVectorEnv.default_id == ENV_ID
    with pytest.raises(ConfigError, match=rf"^{ENV_ID}: reward_typ: unknown keyword argument"):
        PumaReachEnv(reward_typ="dense")
    env = PumaReachVectorEnv(N, task="pose")
    env.reset(seed=0)
    assert env.env_id == ENV_ID
    assert _message(lambda: env.step("abc")).startswith(f"{ENV_ID}: actions: got str")
    with pytest.raises(ConfigError, match=rf"^{ENV_ID}: env_id: got 3; allowed: a registered id"):
        PumaReachEnv(env_id=3)  # type: ignore[arg-type]


def test_a_users_own_registration_is_named_by_its_id() -> None:
    own = "my/OwnReach-v0"
    if own not in gym.registry:
        gym.register(own, entry_point="ikservo.sim.env.reach:PumaReachEnv", max_episode_steps=5)
    env = gym.make(own)
    env.reset(seed=0)
    assert env.unwrapped.env_id == own  # type: ignore[attr-defined]
    assert _message(lambda: env.step([0.0])).startswith(f"{own}: action: got list")
